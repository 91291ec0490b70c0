"""Fault injection on the controller's topics: a test node that sends raw or forged messages.

:class:`FaultInjector` stands where the simulator and the reference node stand: it publishes
measurements and references of its own making (any stamp, any indices, malformed values) to a
running ``mpc_node`` and keeps every command and status it answers with. The fault campaigns
(``bench/faults``) and the suite's fault tests are built on it.

Import it as ``quad_mpc.testing.faults`` (it imports rclpy and the messages, so the plugin
itself does not load it).

Examples
--------
In a test with the ``ros_graph`` fixture (docs/guides/testing.md has it as a test the suite runs):

>>> from quad_mpc.testing.faults import FaultInjector, hover_reference   # doctest: +SKIP
>>> ros_graph.start("mpc_node", params={"mode": "lockstep"})             # doctest: +SKIP
>>> injector = FaultInjector(ros_graph)                                  # doctest: +SKIP
>>> assert injector.wait_for_mpc_node()                                  # doctest: +SKIP
>>> injector.pub_ref.publish(hover_reference(0, n=4, x=[float("nan")] * 4))  # doctest: +SKIP
>>> stamp = injector.handshake(0)           # answered: a command and a status  # doctest: +SKIP
>>> injector.close()                                                     # doctest: +SKIP
"""

from __future__ import annotations

import shutil
import signal
import time
from typing import Any, Callable, Sequence

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.process import NodeProcess
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.testing.graph import RosGraph, spin_until
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, ReferenceTrajectory
from quad_sim.params import VehicleParams

_VEHICLE = VehicleParams()
#: Input bounds of the default vehicle, shape (4,): thrust [N], roll, pitch, yaw torques [N m].
LOWER, UPPER = _VEHICLE.input_bounds()
#: The hover command of the default vehicle, shape (4,) (thrust [N], torques [N m]).
HOVER = np.array([_VEHICLE.hover_thrust, 0.0, 0.0, 0.0])
#: State indices the simulator's position sensor measures: x, y, z, roll, pitch, yaw.
MEASURED = [0, 1, 2, 6, 7, 8]
#: A measurement at hover 1 m up (NED): x, y, z [m], roll, pitch, yaw [rad].
HOVER_Y = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
#: ``mpc_node``'s default control period [s].
TS = 0.02
#: Nanoseconds per millisecond.
MS = 1_000_000
#: Statuses of a controller that controls normally (not holding, not failed).
NORMAL = {MpcStatus.MODE_MPC, MpcStatus.MODE_SHIFTED_PLAN, MpcStatus.MODE_FALLBACK_LQR}


class FaultInjector:
    """A test's node on the controller's topics: publishes measurements and references of the
    test's making, keeps the commands and statuses it receives.

    Parameters
    ----------
    context : rclpy.context.Context or RosGraph
        An initialised context (e.g. from :func:`quad_mpc.testing.ros_context`) on the domain of
        the ``mpc_node`` under test, or a :class:`~quad_mpc.testing.RosGraph` (its context).
    name : str
        The node's name.

    Attributes
    ----------
    node : rclpy.node.Node
        The injector's node (add publishers of forged types to it).
    pub_meas, pub_ref : rclpy.publisher.Publisher
        Publishers on the measurement topic (``DATA`` QoS) and the reference topic
        (``LATCHED``): publish any message on them, well-formed or not.
    controls, statuses : list of (int, message)
        Every ``ControlInput`` and ``MpcStatus`` received, with its arrival wall time [ns].
    """

    def __init__(self, context: Any, name: str = "fault_injector") -> None:
        if isinstance(context, RosGraph):
            context.node                # makes the graph's context
            context = context.context
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pub_meas = self.node.create_publisher(Measurement, TOPICS["measurement"], DATA)
        self.pub_ref = self.node.create_publisher(ReferenceTrajectory, TOPICS["reference"],
                                                  LATCHED)
        self.controls: list[tuple[int, ControlInput]] = []
        self.statuses: list[tuple[int, MpcStatus]] = []
        self.node.create_subscription(ControlInput, TOPICS["control"],
                                      lambda m: self.controls.append((time.time_ns(), m)), DATA)
        self.node.create_subscription(MpcStatus, TOPICS["status"],
                                      lambda m: self.statuses.append((time.time_ns(), m)), DATA)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin (2 ms steps) until ``predicate()`` holds or ``timeout`` [s] passes; returns
        ``predicate()``."""
        return spin_until(self.executor, predicate, timeout, step=0.002)

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds``, taking what arrives."""
        self.spin_until(lambda: False, seconds)

    def wait_for_mpc_node(self, timeout: float = 30.0) -> bool:
        """True once an ``mpc_node`` is matched both ways (it subscribes to the injector's
        measurements and references, publishes commands and statuses); False after
        ``timeout`` [s]."""
        return self.spin_until(
            lambda: (self.pub_meas.get_subscription_count() >= 1
                     and self.pub_ref.get_subscription_count() >= 1
                     and self.node.count_publishers(TOPICS["control"]) >= 1
                     and self.node.count_publishers(TOPICS["status"]) >= 1), timeout)

    def measurement(self, stamp_ns: int, indices: Sequence[int] = MEASURED,
                    values: Sequence[float] = HOVER_Y) -> None:
        """Publish a measurement stamped ``stamp_ns`` [ns] of the states ``indices`` with
        ``values`` (default: hover at 1 m; any lengths, to forge bad ones)."""
        msg = Measurement()
        msg.header.stamp = cv.ns_to_time(stamp_ns)
        msg.header.frame_id = cv.WORLD_NED
        msg.indices = bytes(indices)
        msg.values = [float(v) for v in values]
        self.pub_meas.publish(msg)

    def start_feed(self, period: float = TS) -> dict:
        """Publish a hover measurement stamped with the wall time every ``period`` [s] while
        ``feed["on"]``; ``feed["last"]`` is the stamp [ns] of the last one sent.

        Returns
        -------
        dict
            The feed's switch and state, ``{"on": True, "last": 0}``.
        """
        feed = {"on": True, "last": 0}

        def tick() -> None:
            if feed["on"]:
                feed["last"] = time.time_ns()
                self.measurement(feed["last"])

        self.node.create_timer(period, tick)
        return feed

    def start_normal_control(self, proc: NodeProcess) -> None:
        """Realtime mode: once ``mpc_node`` (process ``proc``) is matched, send a 4000 s
        hover reference and wait until the node controls normally (a :data:`NORMAL` status)
        from the fed measurements (:meth:`start_feed`).

        Raises
        ------
        AssertionError
            Not matched within 30 s or not controlling within 20 s; the message is the
            process's output.
        """
        assert self.wait_for_mpc_node(), proc.output()
        self.pub_ref.publish(hover_reference(time.time_ns(), n=400, dt=10.0))
        assert self.spin_until(lambda: self.statuses and self.statuses[-1][1].mode in NORMAL,
                               20.0), proc.output()

    def handshake(self, stamp_ns: int, timeout: float = 30.0) -> int:
        """Lockstep mode: send measurements (stamps from ``stamp_ns`` [ns], 20 ms apart) until
        one is answered with a command and a status; the answers to tries sent while the
        endpoints were still matching may be lost. Then spin 0.3 s for stragglers.

        Returns
        -------
        int
            The next unused stamp [ns].
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.measurement(stamp_ns)
            stamp_ns += 20 * MS
            if self.spin_until(lambda: self.controls and self.statuses, 0.5):
                break
        self.spin_for(0.3)
        return stamp_ns

    def close(self) -> None:
        """Shut the executor down and destroy the node (the context stays the caller's)."""
        self.executor.shutdown()
        self.node.destroy_node()


def hover_reference(start_ns: int, n: int = 50, dt: float = 0.1, z: float = -1.0,
                    **fields: Any) -> ReferenceTrajectory:
    """A hover reference at (0, 0, ``z``) [m, NED] starting at ``start_ns`` [ns].

    Parameters
    ----------
    start_ns : int
        Header stamp and ``start_time`` [ns].
    n : int
        Number of samples of each of ``x``, ``y``, ``z``, ``yaw``.
    dt : float
        Sample spacing [s].
    z : float
        Height [m] (NED: negative is up).
    **fields
        Message fields to override (e.g. ``revision=3``, or a malformed ``x``).
    """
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


def check_command(msg: ControlInput, figures: dict) -> np.ndarray:
    """Count a received command in ``figures`` (keys ``commands``, ``non_finite``,
    ``out_of_bounds``, which must exist); returns it as an array, shape (4,)."""
    u = np.array([msg.u1, msg.u2, msg.u3, msg.u4])
    figures["commands"] += 1
    if not np.all(np.isfinite(u)):
        figures["non_finite"] += 1
    elif np.any(u < LOWER) or np.any(u > UPPER):
        figures["out_of_bounds"] += 1
    return u


def stop_and_report(proc: NodeProcess, figures: dict) -> None:
    """SIGINT ``proc`` and put its ``exit_code``, a ``traceback`` flag (a Python traceback in
    its output) and its ``log_tail`` (last 2000 characters) into ``figures``; then remove its
    log directory (``proc.dir``, if it has one)."""
    figures["exit_code"] = proc.stop(signal.SIGINT)
    out, err = proc.output()
    figures["traceback"] = "Traceback" in out + err
    figures["log_tail"] = (out + err)[-2000:]
    if getattr(proc, "dir", None) is not None:
        shutil.rmtree(proc.dir, ignore_errors=True)
