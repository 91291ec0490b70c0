"""Helpers for tests that use the ROS 2 runtime: contexts, executables, processes, spinning."""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterator, Sequence

import rclpy
from rclpy.context import Context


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
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path} is not an executable")
    return str(path)


class Proc:
    """A project executable running as its own process, with its output captured to files."""

    def __init__(self, name: str, args: Sequence[str] = (), env: dict | None = None,
                 package: str = "quad_mpc") -> None:
        self.name = name
        self.dir = Path(tempfile.mkdtemp(prefix=f"{name}_", dir=_LOG_ROOT))
        self.out = open(self.dir / "stdout.txt", "w+")
        self.err = open(self.dir / "stderr.txt", "w+")
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        self.popen = subprocess.Popen([executable(name, package), *args], stdout=self.out,
                                      stderr=self.err, env=full_env, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` and wait; kill after ``timeout``. Returns the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        return self.popen.returncode

    def wait(self, timeout: float) -> int:
        return self.popen.wait(timeout)

    def output(self) -> tuple[str, str]:
        self.out.flush()
        self.err.flush()
        return ((self.dir / "stdout.txt").read_text(), (self.dir / "stderr.txt").read_text())

    def __enter__(self) -> "Proc":
        return self

    def __exit__(self, *exc) -> None:
        if self.popen.poll() is None:
            self.stop(signal.SIGKILL if exc[0] else signal.SIGINT)
        self.out.close()
        self.err.close()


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
