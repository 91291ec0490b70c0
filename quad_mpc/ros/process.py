"""The one way the project starts its executables as processes (``launch``, ``replay``, tests).

``launch`` is not on PyPI, so runs are started here: each executable is resolved the way
``ros2 run`` resolves it (ament index -> package prefix -> ``lib/<package>/<exe>``), gets its
parameters as a ROS params file (``/**:`` wildcard), its own process session (a Ctrl-C at the
terminal reaches the parent, which stops the children in order) and a log file, and is stopped
with SIGINT, then SIGKILL after a grace period.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import yaml

from quad_sim.errors import QuadError


class LaunchError(QuadError, FileNotFoundError):
    """An executable or the package that holds it cannot be found."""


def executable(name: str, package: str = "quad_mpc") -> Path:
    """``<prefix>/lib/<package>/<name>`` resolved through the ament index, like ``ros2 run``.

    Raises
    ------
    LaunchError
        The package is not in the ament index (workspace not sourced) or the file is missing or
        not executable (workspace not built).
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise LaunchError(f"package {package} not found in the ament index (source the "
                          f"workspace's setup script, e.g. `source env.sh`)") from None
    path = prefix / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise LaunchError(f"{path} is not an executable (build the workspace: "
                          f"scripts/bootstrap.sh)")
    return path


def write_params_file(path: Path, params: Mapping[str, Any],
                      sections: Mapping[str, Mapping[str, Any]] | None = None) -> Path:
    """Write ``params`` as a ROS params file that applies to any node name (``/**:``), and
    ``sections`` (fully qualified node name -> its parameters) for named nodes."""
    data = {"/**": {"ros__parameters": dict(params)}}
    data.update({name: {"ros__parameters": dict(p)} for name, p in (sections or {}).items()})
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


#: The signals that stop an orchestrator (Ctrl-C, ``kill``).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (``signum`` says which); exit code ``128 + signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def _raise_interrupted(signum: int, frame: Any) -> None:  # noqa: ARG001 - handler signature
    raise Interrupted(signum)


@contextlib.contextmanager
def signals_raising() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread while the block runs
    (SIGTERM's default would end the process without running any ``finally``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        signal.signal(sig, _raise_interrupted)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def signals_deferred() -> Iterator[list[int]]:
    """Hold SIGINT/SIGTERM while the block runs; yields the list of those that arrived.

    For what must not be cut in half by a (second) Ctrl-C: starting a child (or it is never
    stopped) and stopping them all (or some are left running). The caller decides what a
    signal that arrived means afterwards. Only the main thread can handle signals; elsewhere
    this does nothing.
    """
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class NodeProcess:
    """A project executable running in its own process session, its output in ``log_dir``.

    Parameters
    ----------
    name : str
        Executable name (``sim_node``, ``mpc_node``, ...).
    log_dir : Path
        Directory for ``<name>.log`` (stdout and stderr, or ``<name>.out``/``<name>.err`` with
        ``split_output``) and ``<name>.params.yaml``.
    params : mapping, optional
        ROS parameters, passed with ``--ros-args --params-file``.
    sections : mapping, optional
        Parameters of named nodes (fully qualified name -> parameters) in the same file, e.g.
        the vehicles of a fleet_node.
    args : sequence of str, optional
        Further command-line arguments (after the params file, inside ``--ros-args`` if
        ``params`` was given).
    env : mapping, optional
        Extra environment variables.
    split_output : bool
        Keep stdout and stderr in separate files (tests read them separately).
    package : str
        Package holding the executable.
    """

    def __init__(self, name: str, log_dir: Path, params: Mapping[str, Any] | None = None,
                 args: Sequence[str] = (), env: Mapping[str, str] | None = None,
                 split_output: bool = False, package: str = "quad_mpc",
                 sections: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        self.name = name
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        argv = [str(executable(name, package))]
        if params is not None:
            pfile = write_params_file(self.log_dir / f"{name}.params.yaml", params, sections)
            argv += ["--ros-args", "--params-file", str(pfile)]
        argv += list(args)
        if split_output:
            self.out_path, self.err_path = (self.log_dir / f"{name}.out",
                                            self.log_dir / f"{name}.err")
        else:
            self.out_path = self.err_path = self.log_dir / f"{name}.log"
        self._out = open(self.out_path, "w+")  # noqa: SIM115 - closed in close()
        self._err = open(self.err_path, "w+") if split_output else None  # noqa: SIM115
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.popen = subprocess.Popen(argv, stdout=self._out,
                                      stderr=self._err or subprocess.STDOUT, env=full_env,
                                      start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        """True while the process runs."""
        return self.popen.poll() is None

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the exit (raises ``subprocess.TimeoutExpired`` after ``timeout`` s)."""
        return self.popen.wait(timeout)

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` if the process still runs."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig``, wait up to ``timeout`` s, then SIGKILL. Returns the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        return self.popen.returncode

    def output(self) -> tuple[str, str]:
        """(stdout, stderr) so far; both are the merged log without ``split_output``."""
        for f in (self._out, self._err):
            if f is not None and not f.closed:
                f.flush()
        read = lambda p: p.read_text(errors="replace") if p.exists() else ""  # noqa: E731
        return read(self.out_path), read(self.err_path)

    def last_lines(self, n: int = 3) -> str:
        """The last ``n`` lines of the log, joined with `` | `` (for one-line error messages)."""
        lines = self.output()[1].strip().splitlines()
        return " | ".join(lines[-n:])

    def close(self) -> None:
        """Close the log files (the process must have exited)."""
        for f in (self._out, self._err):
            if f is not None and not f.closed:
                f.close()

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.popen.poll() is None:
            self.stop(signal.SIGKILL if exc[0] else signal.SIGINT)
        self.close()
