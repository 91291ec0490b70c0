"""Shared pieces of the fault campaigns: constants, the injecting client node, checks."""

from __future__ import annotations

import shutil
import signal
import time
from pathlib import Path

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, ReferenceTrajectory
from quad_sim.params import VehicleParams
from quad_mpc.testing import Proc, spin_until


REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "sample"
#: CI shares of the campaigns (bench/reliability.py --full: 1000 / 100 / 100 + 20 / 50 / 1000 /
#: 10,000 + 5000).
CI = {"malformed": 100, "dropouts": 5, "clean_stops": 3, "kills": 2, "sigint": 4,
      "corrupt_bags": 100, "interrupts": 3, "replay_interrupts": 4, "early_interrupts": 3,
      "stamps": 1000, "flood": 5000}

VEHICLE = VehicleParams()
LOWER, UPPER = VEHICLE.input_bounds()
HOVER = np.array([VEHICLE.hover_thrust, 0.0, 0.0, 0.0])
MEASURED = [0, 1, 2, 6, 7, 8]
HOVER_Y = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
TS = 0.02                      # mpc_node's default control period [s]
MS = 1_000_000                 # ns per ms
NORMAL = {MpcStatus.MODE_MPC, MpcStatus.MODE_SHIFTED_PLAN, MpcStatus.MODE_FALLBACK_LQR}


def stop_and_report(proc: Proc, fig: dict) -> None:
    """SIGINT ``proc``; its exit code, a traceback flag and its log tail go into ``fig``; its
    log files are removed."""
    fig["exit_code"] = proc.stop(signal.SIGINT)
    out, err = proc.output()
    fig["traceback"] = "Traceback" in out + err
    fig["log_tail"] = (out + err)[-2000:]
    shutil.rmtree(proc.dir, ignore_errors=True)


def check_command(msg: ControlInput, figures: dict) -> np.ndarray:
    """Count a received command; non-finite or out-of-bounds ones are counted separately."""
    u = np.array([msg.u1, msg.u2, msg.u3, msg.u4])
    figures["commands"] += 1
    if not np.all(np.isfinite(u)):
        figures["non_finite"] += 1
    elif np.any(u < LOWER) or np.any(u > UPPER):
        figures["out_of_bounds"] += 1
    return u


class Client:
    """The test's own node: publishes measurements/references, records controls/statuses."""

    def __init__(self, ctx, name: str = "fault_injector") -> None:
        self.node = Node(name, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.pub_meas = self.node.create_publisher(Measurement, TOPICS["measurement"], DATA)
        self.pub_ref = self.node.create_publisher(ReferenceTrajectory, TOPICS["reference"],
                                                  LATCHED)
        self.controls: list[tuple[int, ControlInput]] = []     # (received [ns], message)
        self.statuses: list[tuple[int, MpcStatus]] = []
        self.node.create_subscription(ControlInput, TOPICS["control"],
                                      lambda m: self.controls.append((time.time_ns(), m)), DATA)
        self.node.create_subscription(MpcStatus, TOPICS["status"],
                                      lambda m: self.statuses.append((time.time_ns(), m)), DATA)

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout, step=0.002)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_for_mpc_node(self, timeout: float = 30.0) -> bool:
        return self.spin_until(
            lambda: (self.pub_meas.get_subscription_count() >= 1
                     and self.pub_ref.get_subscription_count() >= 1
                     and self.node.count_publishers(TOPICS["control"]) >= 1
                     and self.node.count_publishers(TOPICS["status"]) >= 1), timeout)

    def measurement(self, stamp_ns: int, indices=MEASURED, values=HOVER_Y) -> None:
        msg = Measurement()
        msg.header.stamp = cv.ns_to_time(stamp_ns)
        msg.header.frame_id = cv.WORLD_NED
        msg.indices = bytes(indices)
        msg.values = [float(v) for v in values]
        self.pub_meas.publish(msg)

    def start_feed(self, period: float = TS) -> dict:
        """Publish a hover measurement stamped with the wall time every ``period`` s while
        ``feed["on"]``; ``feed["last"]`` is the stamp [ns] of the last one sent."""
        feed = {"on": True, "last": 0}

        def tick() -> None:
            if feed["on"]:
                feed["last"] = time.time_ns()
                self.measurement(feed["last"])

        self.node.create_timer(period, tick)
        return feed

    def start_normal_control(self, proc: Proc) -> None:
        """Realtime: once the mpc_node is matched, send a 4000 s reference and wait until the
        node controls normally from the fed measurements."""
        assert self.wait_for_mpc_node(), proc.output()
        self.pub_ref.publish(reference(time.time_ns(), n=400, dt=10.0))
        assert self.spin_until(lambda: self.statuses and self.statuses[-1][1].mode in NORMAL,
                               20.0), proc.output()

    def handshake(self, stamp_ns: int, timeout: float = 30.0) -> int:
        """Lockstep: send measurements until one is answered (both directions matched; the
        answers to earlier tries may be lost while matching). Returns the next free stamp."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.measurement(stamp_ns)
            stamp_ns += 20 * MS
            if self.spin_until(lambda: self.controls and self.statuses, 0.5):
                break
        self.spin_for(0.3)          # stragglers
        return stamp_ns

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def reference(start_ns: int, n: int = 50, dt: float = 0.1, z: float = -1.0,
              **fields) -> ReferenceTrajectory:
    """A hover reference at (0, 0, z) with ``n`` samples; ``fields`` override message fields."""
    msg = ReferenceTrajectory()
    msg.header.stamp = cv.ns_to_time(start_ns)
    msg.header.frame_id = cv.WORLD_NED
    msg.start_time = cv.ns_to_time(start_ns)
    msg.name = "fault_test"
    msg.t0, msg.dt = 0.0, dt
    msg.x, msg.y, msg.z, msg.yaw = [0.0] * n, [0.0] * n, [z] * n, [0.0] * n
    for key, value in fields.items():
        setattr(msg, key, value)
    return msg
