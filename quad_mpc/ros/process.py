"""The one way the project starts its executables as processes (``launch``, ``replay``, tests).

``launch`` is not on PyPI, so runs are started here: each executable is resolved the way
``ros2 run`` resolves it (ament index -> package prefix -> ``lib/<package>/<exe>``), gets its
parameters as a ROS params file (``/**:`` wildcard), its own process session (a Ctrl-C at the
terminal reaches the parent, which stops the children in order) and a log file, and is stopped
with SIGINT, then SIGKILL after a grace period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from quad_mpc.signals import signals_deferred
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
    prefix : sequence of str, optional
        Command words that run the executable, e.g. ``("ip", "netns", "exec", "hostA")`` for
        a network namespace; they must ``exec`` it (the process is the node's: signals reach
        the node).
    """

    def __init__(self, name: str, log_dir: Path, params: Mapping[str, Any] | None = None,
                 args: Sequence[str] = (), env: Mapping[str, str] | None = None,
                 split_output: bool = False, package: str = "quad_mpc",
                 sections: Mapping[str, Mapping[str, Any]] | None = None,
                 prefix: Sequence[str] = ()) -> None:
        self.name = name
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        argv = [*prefix, str(executable(name, package))]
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


class ServedNode:
    """A project executable started once to serve runs (``QUAD_MPC_SERVE=1``, see
    :mod:`quad_mpc.ros.serve`): :meth:`run` starts one of its runs.

    Parameters
    ----------
    name : str
        Executable name.
    log_dir : Path
        Where the server's own output goes (``<name>.serve.log``: what happens outside runs).
    env : mapping, optional
        Extra environment variables (e.g. ROS_DOMAIN_ID: a server stays on its domain).
    """

    def __init__(self, name: str, log_dir: Path, env: Mapping[str, str] | None = None,
                 package: str = "quad_mpc") -> None:
        import queue

        self.name = name
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f"{name}.serve.log"
        self._log = open(self.log_path, "w")  # noqa: SIM115 - closed in close()
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {}),
                    "QUAD_MPC_SERVE": "1", "QUAD_MPC_SERVE_LOG": str(self.log_path)}
        self.popen = subprocess.Popen([str(executable(name, package))], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._log, env=full_env,
                                      text=True, bufsize=1, start_new_session=True)
        self.events: queue.Queue = queue.Queue()
        self.current: ServedRun | None = None
        self.runs = 0                 # runs served that ended normally
        threading.Thread(target=self._read, name=f"{name}-replies", daemon=True).start()

    def _read(self) -> None:
        import json

        for line in self.popen.stdout:
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if event.get("event") == "done" and self.current is not None:
                self.runs += 1
                self.current.finish(int(event.get("code", 1)))
            self.events.put(event)

    def alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def idle(self) -> bool:
        """Alive and not running a run."""
        return self.alive() and (self.current is None or self.current.returncode is not None)

    def command(self, **cmd: Any) -> bool:
        """Send a command line; False if the server is gone."""
        import json

        try:
            self.popen.stdin.write(json.dumps(cmd) + "\n")
            self.popen.stdin.flush()
            return True
        except (BrokenPipeError, OSError, ValueError):
            return False

    def run(self, log_dir: Path, params: Mapping[str, Any] | None = None,
            args: Sequence[str] = ()) -> "ServedRun":
        """Start a run of this node: ``params`` as its params file, ``args`` further
        ``--ros-args``; its output goes to ``log_dir/<name>.log``."""
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        ros_args: list[str] = []
        if params is not None:
            pfile = write_params_file(log_dir / f"{self.name}.params.yaml", params)
            ros_args += ["--params-file", str(pfile)]
        ros_args += list(args)
        self.current = ServedRun(self, log_dir / f"{self.name}.log")
        if not self.command(cmd="run", ros_args=ros_args, log=str(self.current.out_path)):
            self.current.finish(self.popen.poll() if self.popen.poll() is not None else -9)
        return self.current

    def close(self, timeout: float = 5.0) -> int:
        """Tell the server to quit (SIGKILL after ``timeout``); returns its exit code."""
        self.command(cmd="quit")
        try:
            self.popen.stdin.close()
        except OSError:
            pass
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait(5)
        if self.current is not None and self.current.returncode is None:
            self.current.finish(self.popen.returncode)
        self._log.close()
        return self.popen.returncode


class ServedRun:
    """One run of a :class:`ServedNode`, with the interface of :class:`NodeProcess` that
    ``quad_mpc.ros.launch`` uses: SIGINT/SIGTERM stop the run's node (the server stays),
    SIGKILL kills the server."""

    def __init__(self, server: ServedNode, out_path: Path) -> None:
        self.server, self.name = server, server.name
        self.out_path = self.err_path = out_path
        self._code: int | None = None
        self._done = threading.Event()

    def finish(self, code: int) -> None:
        self._code = code
        self._done.set()

    @property
    def pid(self) -> int:
        return self.server.popen.pid

    @property
    def returncode(self) -> int | None:
        if self._code is None and not self.server.alive():
            self.finish(self.server.popen.returncode)
        return self._code

    def alive(self) -> bool:
        return self.returncode is None

    def wait(self, timeout: float | None = None) -> int:
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired(self.name, timeout)
        return self._code

    def send_signal(self, sig: int) -> None:
        if self.returncode is not None:
            return
        if sig == signal.SIGKILL:
            self.server.popen.kill()
        else:
            self.server.command(cmd="stop")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Stop the run (``sig`` as for a process), SIGKILL of the server after ``timeout``."""
        self.send_signal(sig)
        deadline = timeout
        while self.returncode is None and deadline > 0:
            self._done.wait(min(0.05, deadline))
            deadline -= 0.05
        if self.returncode is None:
            self.server.popen.kill()
            self.server.popen.wait(5)
            self.finish(self.server.popen.returncode)
        return self._code

    def output(self) -> tuple[str, str]:
        text = self.out_path.read_text(errors="replace") if self.out_path.exists() else ""
        return text, text

    def last_lines(self, n: int = 3) -> str:
        return " | ".join(self.output()[1].strip().splitlines()[-n:])

    def close(self) -> None:
        """Nothing to close: the server writes the log."""


class NodePool:
    """Served node processes, one per executable, on one ROS domain: each is started on its
    first run and serves the runs after it (a dead one is started again).

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, log_dir: Path, domain_id: int | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.env = None if domain_id is None else {"ROS_DOMAIN_ID": str(int(domain_id))}
        self.domain_id = domain_id
        self.servers: dict[str, ServedNode] = {}

    def warm(self, names: Sequence[str]) -> bool:
        """Every one of ``names`` is served by a live, idle process that served a run before
        (its DDS participant and the others' know each other: new endpoints match within
        milliseconds)."""
        return all(name in self.servers and self.servers[name].idle
                   and self.servers[name].runs > 0 for name in names)

    def start(self, names: Sequence[str]) -> None:
        """Start the servers of ``names`` now (each imports and joins the graph meanwhile),
        before their first run asks for them."""
        for name in names:
            if name not in self.servers:
                self.servers[name] = ServedNode(name, self.log_dir, env=self.env)

    def run(self, name: str, log_dir: Path, params: Mapping[str, Any] | None = None,
            args: Sequence[str] = ()) -> ServedRun:
        server = self.servers.get(name)
        if server is None or not server.idle:
            if server is not None:
                server.close(timeout=1.0)
            server = self.servers[name] = ServedNode(name, self.log_dir, env=self.env)
        return server.run(log_dir, params, args)

    def close(self, timeout: float = 2.0) -> None:
        """Quit every server at once: SIGKILL for any still there after ``timeout`` [s], so a
        Ctrl-C of reproduce ends every child within 5 s.

        SIGINT/SIGTERM are held meanwhile (a Ctrl-C cut into a serial close left the servers
        not yet closed running) and raised again afterwards, so the caller still sees them.
        """
        self.close_all([self], timeout)

    @staticmethod
    def close_all(pools: Sequence["NodePool"], timeout: float = 2.0) -> None:
        """:meth:`close` of every pool of ``pools`` at once: every server is told to quit
        before any is waited for, so the pools end in the time of one."""
        with signals_deferred() as got:
            servers = [server for pool in pools for server in pool.servers.values()]
            for pool in pools:
                pool.servers.clear()
            for server in servers:
                server.command(cmd="quit")
            deadline = time.monotonic() + timeout
            for server in servers:
                server.close(timeout=max(0.05, deadline - time.monotonic()))
        if got:
            signal.raise_signal(got[0])

    def __enter__(self) -> "NodePool":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
