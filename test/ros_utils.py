"""Helpers for tests that use the ROS 2 runtime: contexts, executables, processes, spinning."""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterator, Sequence

import rclpy
from rclpy.context import Context

from quad_mpc.ros import process


#: Every Proc's output directory lives under one root per test session, removed when the session
#: ends; QUAD_MPC_KEEP_TEST_LOGS=1 keeps it (its path is printed) for a post-mortem.
_LOG_ROOT = Path(tempfile.mkdtemp(prefix="quad_test_logs_"))


def _remove_log_root() -> None:
    if os.environ.get("QUAD_MPC_KEEP_TEST_LOGS"):
        print(f"test process logs kept in {_LOG_ROOT}")
    else:
        shutil.rmtree(_LOG_ROOT, ignore_errors=True)


atexit.register(_remove_log_root)


def executable(name: str, package: str = "quad_mpc") -> str:
    """Resolve an executable the way ``ros2 run`` does: ament index prefix + lib/<pkg>/<exe>."""
    return str(process.executable(name, package))


class Proc(process.NodeProcess):
    """A project executable running as its own process, its stdout and stderr in separate files
    under the session's log root."""

    def __init__(self, name: str, args: Sequence[str] = (), env: dict | None = None,
                 package: str = "quad_mpc") -> None:
        self.dir = Path(tempfile.mkdtemp(prefix=f"{name}_", dir=_LOG_ROOT))
        super().__init__(name, self.dir, args=args, env=env, split_output=True,
                         package=package)


@contextlib.contextmanager
def ros_context() -> Iterator[Context]:
    """A fresh rclpy context for in-process node tests (no signal handlers installed)."""
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, predicate: Callable[[], bool], timeout: float,
               step: float = 0.02) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return predicate()


def wait_for_graph(node, subscribers: dict[str, set[str]], timeout: float = 30.0) -> None:
    """Wait until every topic has subscriptions from (at least) the named nodes, so that a
    run starts only once the recorder and the controller listen (not just anybody)."""
    def ready() -> bool:
        return all(names <= {i.node_name for i in node.get_subscriptions_info_by_topic(t)}
                   for t, names in subscribers.items())
    deadline = time.monotonic() + timeout
    while not ready():
        assert time.monotonic() < deadline, f"graph not ready: {subscribers}"
        time.sleep(0.05)
