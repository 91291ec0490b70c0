"""What every quad_mpc node shares: the Jazzy-style ``main()``, parameter declaration with
descriptors, and clean shutdown.

Shutdown: SIGINT and SIGTERM only set a flag (rclpy's own handlers are disabled), so the spin
loop returns and the node's :meth:`QuadNode.on_stop` still runs with a live context -- the
controller can publish its final safe command and the recorder can close its bag complete --
before ``destroy_node`` and ``rclpy.try_shutdown``. Exit code 0, no traceback.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import threading
from typing import Any, Callable, Sequence

import rclpy
import yaml
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from quad_mpc.ros.dds import configure_dds
from quad_mpc.stamps import StampGuard, clip

#: Executor used by the nodes: "events" (rclpy.experimental.EventsExecutor, measured ~2.5x faster
#: round trips here, see bench/) or "single" (SingleThreadedExecutor).
EXECUTOR_ENV = "QUAD_MPC_EXECUTOR"


def to_param_value(value: Any) -> Any:
    """Config value -> ROS parameter value (mappings as YAML text, numeric lists as floats)."""
    if isinstance(value, dict):
        return yaml.safe_dump(value, default_flow_style=True).strip()
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return value


class QuadNode(Node):
    """Base class: parameter helpers, a stop hook and an exit code."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.finished = False      # set True to end spinning (e.g. a run reached its duration)
        self.exit_code = 0
        self.qos_events: dict[str, int] = {}   # "<topic> <event>" -> count (logged at stop)
        self.lost: dict[str, int] = {}         # topic -> samples lost before reaching us

    # ------------------------------------------------------------------ QoS events
    def watch(self, topic: str, on_lost: Callable[[], None] | None = None,
              on_deadline: Callable[[], None] | None = None) -> SubscriptionEventCallbacks:
        """QoS event callbacks for a subscription to ``topic``, counted in ``qos_events``.

        ``on_lost`` runs when the last publisher goes away (its node stopped, or its process
        died and the DDS participant lease ran out); this needs no QoS agreement with the
        publisher, unlike liveliness. ``on_deadline`` runs on every requested-deadline miss
        (only with a subscription QoS that requests a deadline). Samples the middleware
        reports lost (rclpy's ``message_lost`` event, the DDS SAMPLE_LOST status: with Fast DDS,
        a reliable writer that dropped samples before they were acknowledged) are counted in
        ``lost`` and logged (throttled). A full keep-last reader queue drops the oldest samples
        without any event: consumers that know their stamp grid count those from the stamps.
        rclpy's default incompatible-QoS warning stays on.
        """
        def count(event: str) -> None:
            key = f"{topic} {event}"
            self.qos_events[key] = self.qos_events.get(key, 0) + 1

        def matched(info) -> None:
            if info.current_count == 0 and info.current_count_change < 0:
                count("publishers lost")
                if on_lost is not None:
                    on_lost()

        def deadline(info) -> None:   # noqa: ARG001 - the totals are in qos_events
            count("deadline missed")
            if on_deadline is not None:
                on_deadline()

        def message_lost(info) -> None:
            self.lost[topic] = self.lost.get(topic, 0) + int(info.total_count_change)
            self.get_logger().warning(f"{topic}: {info.total_count_change} message(s) lost "
                                      f"before reaching this node ({self.lost[topic]} so far)",
                                      throttle_duration_sec=1.0)

        return SubscriptionEventCallbacks(matched=matched, deadline=deadline,
                                          message_lost=message_lost)

    # ------------------------------------------------------------------ received stamps
    def stamp_ok(self, guard: StampGuard, what: str, stamp_ns: int, now_ns: int | None = None,
                 **kwargs: Any) -> bool:
        """``guard.check`` on a received message's stamp; a rejection is logged (throttled,
        at most 1 KB). Returns True if the message may be used."""
        cause = guard.check(stamp_ns, now_ns, **kwargs)
        if cause is None:
            return True
        self.get_logger().warning(clip(
            f"{what} stamped {stamp_ns} ns rejected: {cause.value} (last accepted "
            f"{guard.last_ns} ns, clock {now_ns} ns; {guard.counts[cause.value]} {cause.value} "
            f"so far, {guard.rejected} in all)"), throttle_duration_sec=1.0)
        return False

    # ------------------------------------------------------------------ parameters
    def declare(self, name: str, default: Any, description: str, *, read_only: bool = False,
                low: float | int | None = None, high: float | int | None = None,
                step: float | int = 0, constraints: str = "") -> Any:
        """Declare a parameter with a full descriptor and return its value.

        Numeric ranges become ``FloatingPointRange``/``IntegerRange`` so ``ros2 param`` and the
        parameter service refuse out-of-range values before the node sees them.
        """
        desc = ParameterDescriptor(description=description, read_only=read_only,
                                   additional_constraints=constraints)
        if low is not None and high is not None:
            if isinstance(default, bool):
                pass
            elif isinstance(default, int):
                desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                   step=int(step))]
            elif isinstance(default, float):
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=float(step))]
        return self.declare_parameter(name, default, desc).value

    def declare_dataclass(self, prefix: str, obj: Any, descriptions: dict[str, str],
                          read_only: bool = True) -> dict[str, Any]:
        """Declare one parameter per field of a (frozen) dataclass instance, defaults from it.

        Tuples become arrays; ``None`` fields are skipped (they keep the dataclass default).
        Returns {field: value} with arrays as lists, ready for ``Dataclass.from_mapping``.
        """
        out: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            default = getattr(obj, f.name)
            if default is None:
                continue
            if isinstance(default, tuple):
                default = list(default)
                if default and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                   for v in default) and any(isinstance(v, float)
                                                             for v in default):
                    default = [float(v) for v in default]
            desc = descriptions.get(f.name, f"{prefix}{f.name} (see the dataclass docs)")
            value = self.declare(f"{prefix}{f.name}", default, desc, read_only=read_only)
            out[f.name] = list(value) if isinstance(value, (list, tuple)) else value
        return out

    def refuse(self, reason: str) -> SetParametersResult:
        """A failed SetParametersResult, logged, for set-parameters callbacks."""
        self.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # ------------------------------------------------------------------ lifecycle
    def on_stop(self) -> None:
        """Called once on SIGINT/SIGTERM or when ``finished`` is set, with a live context."""


def make_executor():
    """The executor selected by QUAD_MPC_EXECUTOR (default: events)."""
    if os.environ.get(EXECUTOR_ENV, "events") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def main_for(factory: Callable[[], QuadNode], args: Sequence[str] | None = None) -> int:
    """Jazzy-style main: init, spin, stop hook, destroy, try_shutdown; returns the exit code."""
    configure_dds()
    stop = threading.Event()

    # SIGINT/SIGTERM are blocked in every thread (the entry points block them before rclpy
    # starts any thread; done again here for callers of main_for) and taken by one waiting
    # thread: OSQP swaps in its own SIGINT handler during a solve, so a signal delivered to a
    # thread while it is installed would be swallowed and the node would keep running.
    # The Python handlers are a second line for threads started with the signals unblocked
    # (anything imported before the mask): they set the same flag instead of killing us.
    signals = {signal.SIGINT, signal.SIGTERM}
    for sig in signals:
        signal.signal(sig, lambda signum, frame: stop.set())
    signal.pthread_sigmask(signal.SIG_BLOCK, signals)

    def _wait_for_stop() -> None:
        signal.sigwait(signals)
        stop.set()

    threading.Thread(target=_wait_for_stop, name="stop-signals", daemon=True).start()
    node: QuadNode | None = None
    code = 0
    try:
        rclpy.init(args=list(sys.argv if args is None else args),
                   signal_handler_options=SignalHandlerOptions.NO)
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not stop.is_set() and not node.finished:
            executor.spin_once(timeout_sec=0.05)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a clear one-line error instead of a traceback
        name = node.get_name() if node is not None else "node"
        print(f"{name}: fatal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("QUAD_MPC_DEBUG"):
            raise
        code = 1
    finally:
        if node is not None:
            try:
                node.on_stop()
            except Exception as exc:  # keep shutting down; say what failed
                print(f"{node.get_name()}: error while stopping: {exc}", file=sys.stderr)
                code = code or 1
            if node.qos_events:
                node.get_logger().info(f"QoS events: {node.qos_events}")
            if node.lost:
                node.get_logger().warning(f"messages lost before reaching the node: {node.lost}")
            node.destroy_node()
        rclpy.try_shutdown()
    return code
