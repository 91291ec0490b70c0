"""Driving nodes from a script (tests, fault campaigns, benches): a fresh rclpy context, spinning
until a condition holds, waiting for the graph, and processes whose logs live under one root.

Kept in the package rather than in the tests because the reliability campaigns in
``bench/faults`` use the same tools as the tests that run a CI-sized share of them.
"""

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

from quad_mpc.ros.process import NodeProcess

#: Every Proc's output directory lives under one root per process (a test session, a campaign),
#: removed when it exits; QUAD_MPC_KEEP_TEST_LOGS=1 keeps it (its path is printed).
_LOG_ROOT = Path(tempfile.mkdtemp(prefix="quad_test_logs_"))


def _remove_log_root() -> None:
    if os.environ.get("QUAD_MPC_KEEP_TEST_LOGS"):
        print(f"test process logs kept in {_LOG_ROOT}")
    else:
        shutil.rmtree(_LOG_ROOT, ignore_errors=True)


atexit.register(_remove_log_root)


class Proc(NodeProcess):
    """A project executable in its own process, its stdout and stderr in separate files in a
    fresh directory (``dir``) under the log root."""

    def __init__(self, name: str, args: Sequence[str] = (), env: dict | None = None,
                 package: str = "quad_mpc") -> None:
        self.dir = Path(tempfile.mkdtemp(prefix=f"{name}_", dir=_LOG_ROOT))
        super().__init__(name, self.dir, args=args, env=env, split_output=True,
                         package=package)


@contextlib.contextmanager
def ros_context() -> Iterator[Context]:
    """A fresh rclpy context for in-process nodes (no signal handlers installed)."""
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
    run starts only once the recorder and the controller listen (not just anybody).

    Raises
    ------
    TimeoutError
        The graph was not complete within ``timeout`` seconds.
    """
    def ready() -> bool:
        return all(names <= {i.node_name for i in node.get_subscriptions_info_by_topic(t)}
                   for t, names in subscribers.items())
    deadline = time.monotonic() + timeout
    while not ready():
        if time.monotonic() > deadline:
            raise TimeoutError(f"graph not ready within {timeout} s: {subscribers}")
        time.sleep(0.05)
