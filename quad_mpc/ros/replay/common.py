"""What replay's modes share: exit codes, errors, the rclpy runtime, bag opening."""

from __future__ import annotations

import signal
import sys
import threading
from typing import Sequence


EXIT_OK, EXIT_DIFFERENT, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

PROG = "replay"

#: Wall seconds waited after --wait-for-subscribers saw every subscriber.
SUBSCRIBER_SETTLE = 0.25


class UsageError(Exception):
    """Bad command line (exit 2)."""


class BadInput(Exception):
    """The bag or the environment cannot serve the request (exit 2)."""


class Interrupted(Exception):
    """SIGINT/SIGTERM arrived."""


class Runtime:
    """rclpy context + signal flag; ``sleep`` raises Interrupted on a signal."""

    def __init__(self, ros_argv: Sequence[str]) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from quad_mpc.ros.dds import configure_dds

        self.stop = threading.Event()
        self.signum = 0
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)
        configure_dds()
        try:
            rclpy.init(args=list(ros_argv), signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - RCLError: bad --ros-args
            raise BadInput(f"cannot initialize ROS: {exc}") from None

    def _on_signal(self, signum, frame) -> None:  # noqa: ARG002 - handler signature
        self.signum = signum
        self.stop.set()

    def check(self) -> None:
        if self.stop.is_set():
            raise Interrupted()

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0 and self.stop.wait(seconds):
            raise Interrupted()
        self.check()

    def close(self) -> None:
        import rclpy

        rclpy.try_shutdown()


def read_bag(path: str, readable_part: bool = False):
    """The bag, opened; a damaged one only with ``readable_part`` (BagError otherwise)."""
    from quad_mpc.bag import BagReader, check_complete, reindex_if_unclosed

    note = reindex_if_unclosed(path)
    if note:
        print(f"{PROG}: note: {note}", file=sys.stderr)

    reader = BagReader(path)     # raises BagError only
    damaged = check_complete(reader, readable_part)   # BagError: refused
    for warning in reader.warnings + ([damaged] if damaged else []):
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    if reader.message_count == 0:
        raise BadInput(f"{path}: the bag contains no readable message")
    return reader


def err(text: str) -> None:
    print(f"{PROG}: {' '.join(str(text).split())}", file=sys.stderr)


def vehicle_namespace(reader, name: str) -> str:
    """The namespace of the bag's vehicle ``name`` (``uav2`` or ``/uav2``)."""
    from quad_mpc.topics import vehicles

    found = vehicles(reader.topics)
    ns = "/" + str(name).strip("/")
    if ns not in found:
        raise BadInput(f"no vehicle {ns} in the bag (its vehicles: {', '.join(found) or 'none'})")
    return ns
