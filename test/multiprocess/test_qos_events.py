"""QoS events between separate node processes (issue 8): a lost controller, a deliberate stop,
and the opt-in measurement deadline.

- ``sim_node`` in lockstep with ``on_timeout: stop`` ends the run (exit code 3, "controller
  lost") as soon as its controller's process dies without a final safe command: the
  ``/quad/control`` subscription loses its last publisher once the DDS participant lease
  (3 s in the project's profile) runs out. Without this it would wait ``lockstep_timeout``.
- A foreign publisher that keeps sending on ``/quad/control`` (another token) does not hide
  the paired controller's death: the simulator looks for the controller itself among the
  topic's publishers while it waits, and ends the run the same way.
- A controller stopped by SIGINT publishes its final safe command first: the simulator logs a
  deliberate stop and does not end the run as a failure.
- ``mpc_node`` in realtime with ``measurement_deadline`` requests that QoS deadline: a missed
  deadline means MODE_STALE_STATE at once, long before ``state_timeout``; a publisher that
  offers no deadline is not matched, and rclpy says which policy is incompatible.
"""

from __future__ import annotations

import random
import re
import signal
import threading
import time

import pytest
from rclpy.node import Node

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import DATA, with_deadline
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, MpcStatus
from quad_mpc.ros.process import NodeProcess
from quad_mpc.testing import RosGraph, wait_for_output
from quad_mpc.testing.faults import FaultInjector, HOVER, NORMAL, TS, check_command

pytestmark = pytest.mark.multiprocess

LEASE = 3.0            # leaseDuration of quad_mpc/ros/resources/fastdds_loopback.xml [s]
TIMEOUT = 60.0         # lockstep_timeout: far longer than any detection below [s]
SIM = ["--ros-args", "-p", "on_timeout:=stop", "-p", f"lockstep_timeout:={TIMEOUT}"]


def _start_pair(graph: RosGraph) -> tuple[NodeProcess, NodeProcess]:
    """A lockstep sim_node and mpc_node on ``graph``, running (the sim logged its start)."""
    sim = graph.start("sim_node", args=SIM)
    mpc = graph.start("mpc_node", args=["--ros-args", "-p", "mode:=lockstep",
                                        "-p", "start_without_reference:=true"])
    assert wait_for_output(sim, "starting the run", 30.0), sim.output()
    time.sleep(0.5)
    assert sim.popen.poll() is None and mpc.popen.poll() is None, sim.output()
    return sim, mpc


def _kill_controller(sim, mpc, wait: float) -> tuple[float, str]:
    """SIGKILL the controller; the sim must end the run as "controller lost" (exit 3).
    Returns the seconds from the kill to the sim's exit and the sim's output."""
    mpc.stop(signal.SIGKILL)
    killed = time.monotonic()
    code = sim.wait(wait)
    elapsed = time.monotonic() - killed
    out, err = sim.output()
    assert code == 3, out + err
    assert "controller lost" in out + err
    print(f"controller lost detected {elapsed:.2f} s after the SIGKILL")
    return elapsed, out + err


def test_sim_ends_the_run_when_its_controller_dies(ros_graph):
    sim, mpc = _start_pair(ros_graph)
    elapsed, text = _kill_controller(sim, mpc, LEASE + 10.0)
    # detected through the participant lease, not the 60 s lockstep timeout
    assert elapsed < LEASE + 5.0, elapsed
    assert "Traceback" not in text


def test_a_foreign_control_publisher_does_not_hide_a_dead_controller(ros_graph):
    """Before, the foreign publisher kept /quad/control's publisher count above 0: the run
    ended only after the 60 s lockstep timeout."""
    sim, mpc = _start_pair(ros_graph)
    stop = threading.Event()
    ros_graph.node                      # the graph's context, for a node of its own
    node = Node("foreign_controller", context=ros_graph.context)
    pub = node.create_publisher(ControlInput, TOPICS["control"], DATA)

    def keep_sending() -> None:
        msg = ControlInput()
        msg.run_token, msg.u1 = random.getrandbits(64) or 1, 30.0
        while not stop.is_set():
            msg.sequence += 1
            pub.publish(msg)
            time.sleep(0.02)

    sender = threading.Thread(target=keep_sending, daemon=True)
    sender.start()
    try:
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        elapsed, text = _kill_controller(sim, mpc, LEASE + 15.0)
        assert "Traceback" not in text
        assert elapsed < TIMEOUT / 2, elapsed
    finally:
        stop.set()
        sender.join(5.0)
        node.destroy_node()


def test_a_stopped_controller_is_not_a_lost_one(ros_graph):
    sim, mpc = _start_pair(ros_graph)
    assert mpc.stop(signal.SIGINT) == 0, mpc.output()
    assert wait_for_output(sim, "controller stopped", LEASE + 10.0), sim.output()
    time.sleep(0.5)
    assert sim.popen.poll() is None, sim.output()     # the run was not ended as a failure
    assert sim.stop(signal.SIGINT) == 0
    out, err = sim.output()
    assert "controller lost" not in out + err and "Traceback" not in out + err


#: The dropout test's state_timeout [s]: the schema's maximum, longer than the test waits for
#: a stale state (STALE_WAIT), so only the deadline event can have caused one.
STATE_TIMEOUT = 60.0
STALE_WAIT = 20.0


def test_measurement_deadline_detects_a_dropout_before_state_timeout(ros_graph):
    """Each dropout switches to MODE_STALE_STATE by the deadline event, not by state_timeout:
    the stale status is stamped with the node's clock when it decided (``_publish_safe``:
    max(measurement stamp, now)), which is less than state_timeout after the last measurement's
    stamp, while the timeout path needs more (the measurement was received after its stamp
    was taken). This holds at any load; how soon (deadline + check period + scheduling) is a
    figure, printed here and by bench/reliability.py (dropouts). Without the requested
    deadline no stale status would come within STALE_WAIT and the test fails."""
    deadline, state_timeout = 0.05, STATE_TIMEOUT
    assert STALE_WAIT < state_timeout
    # Fed with wall-clock stamps and no simulator: the controller runs on wall time.
    args = ["--ros-args", "-p", "mode:=realtime", "-p", "use_sim_time:=false",
            "-p", f"state_timeout:={state_timeout}",
            "-p", f"measurement_deadline:={deadline}"]
    fig = {"commands": 0, "non_finite": 0, "out_of_bounds": 0}
    proc = ros_graph.start("mpc_node", args=args)
    client = FaultInjector(ros_graph, "deadline_injector")
    # the injector's own measurement publisher offers no deadline: it must not match. This one
    # offers the same deadline as requested.
    plain = client.pub_meas
    client.pub_meas = client.node.create_publisher(
        Measurement, TOPICS["measurement"], with_deadline(DATA, deadline))
    feed = client.start_feed()
    try:
        client.start_normal_control(proc)
        latencies = []
        for _ in range(3):
            feed["on"] = True
            client.spin_for(0.3)
            feed["on"] = False
            last, k0, c0 = feed["last"], len(client.statuses), len(client.controls)

            def dropout_stale() -> list:
                """Stale statuses decided after the last measurement was sent (one
                stamped earlier answers a gap in the feed, e.g. a starved sender)."""
                return [(r, s) for r, s in client.statuses[k0:]
                        if s.mode == MpcStatus.MODE_STALE_STATE
                        and cv.time_to_ns(s.header.stamp) >= last]

            assert client.spin_until(dropout_stale, STALE_WAIT), proc.output()
            received, status = dropout_stale()[0]
            latencies.append((received - last) * 1e-9)
            # decided (the status stamp: the node's clock) before state_timeout could
            # have expired: the deadline event did it
            decided = cv.time_to_ns(status.header.stamp) - last
            assert decided < state_timeout * 1e9, (decided, proc.output())

            def stale_commands() -> list:
                return [m for _, m in client.controls[c0:]
                        if cv.time_to_ns(m.header.stamp) > last + (deadline + TS) * 1e9]

            assert client.spin_until(stale_commands, STALE_WAIT), proc.output()
            assert all((check_command(m, fig) == HOVER).all() for m in stale_commands())
        # deadline + one deadline-check period + scheduling (a figure, no bound here)
        print("deadline detection latencies [s]:", latencies)
        # the other cause of an immediate stale state did not occur (it does at the end,
        # when the client leaves)
        assert "measurement source lost" not in "".join(proc.output())
        # fresh data: normal control again
        feed["on"] = True
        resume = time.time_ns()
        assert client.spin_until(lambda: any(
            s.mode in NORMAL and cv.time_to_ns(s.header.stamp) >= resume
            for _, s in client.statuses), STALE_WAIT)
        assert plain.get_subscription_count() == 0     # incompatible: not matched
    finally:
        client.close()
    assert proc.stop(signal.SIGINT) == 0
    out, err = proc.output()
    assert "measurement deadline missed" in out + err and "Traceback" not in out + err
    # QuadNode.watch counts every deadline event (the log line is throttled): >= 1 a dropout
    events = re.search(r"'measurement deadline missed': (\d+)", out + err)
    assert events and int(events.group(1)) >= len(latencies), out + err
    assert "incompatible QoS" in out + err and "DEADLINE" in out + err    # rclpy's warning
    assert fig["non_finite"] == fig["out_of_bounds"] == 0

