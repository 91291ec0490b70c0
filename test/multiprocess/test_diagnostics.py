"""/diagnostics on a real graph: every node reports ``<node>: <task>`` statuses once a second;
the simulator is STALE until a controller confirms, and a controller whose solves overrun the
solver's budget (``mpc.time_limit``) reports WARN for them (ERROR beyond the control period)."""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from ros_utils import Proc, ros_context

pytestmark = pytest.mark.multiprocess


def test_a_controller_over_budget_is_reported_and_every_node_reports():
    statuses: list[DiagnosticStatus] = []
    with ros_context() as ctx:
        probe = Node("diagnostics_probe", context=ctx)
        probe.create_subscription(DiagnosticArray, "/diagnostics",
                                  lambda m: statuses.extend(m.status), 100)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(probe)

        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)

        # 1 us: every solve overruns the budget (lockstep bounds solves by iterations only).
        with Proc("reference_node", ["--ros-args", "-p", "trajectory.type:=hover"]) as ref, \
                Proc("sim_node", ["--ros-args", "-p", "duration:=20.0"]) as sim:
            spin(3.0)   # the simulator waits for a controller: STALE
            with Proc("mpc_node", ["--ros-args", "-p", "mpc.time_limit:=0.000001"]):
                end = time.monotonic() + 120
                while sim.alive() and time.monotonic() < end:
                    spin(0.2)
                code = sim.wait(5)
                spin(2.5)   # the period holding the run's last steps, and one more
            assert code == 0, sim.output()
            assert ref.alive()
        probe.destroy_node()

    by_name: dict[str, list[DiagnosticStatus]] = {}
    for s in statuses:
        by_name.setdefault(s.name, []).append(s)
    assert {"sim_node: simulation", "sim_node: qos", "mpc_node: controller", "mpc_node: qos",
            "reference_node: reference", "reference_node: qos"} <= set(by_name), set(by_name)
    assert all(s.hardware_id == "quad" for s in statuses)
    sim_levels = [s.level for s in by_name["sim_node: simulation"]]
    assert sim_levels[0] == DiagnosticStatus.STALE, sim_levels
    over = [s for s in by_name["mpc_node: controller"]
            if s.level in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)]
    assert over and "solve time over budget" in over[0].message, by_name["mpc_node: controller"]
    values = dict((kv.key, kv.value) for kv in over[0].values)
    assert float(values["solve time max [s]"]) > float(values["solve time budget [s]"]) == 1e-6
    ref_status = by_name["reference_node: reference"][-1]
    assert ref_status.level == DiagnosticStatus.OK and "revision 0" in ref_status.message
