"""A node process that serves one run after another (``QUAD_MPC_SERVE=1``).

Starting a run's four node processes costs about 1 s of CPU each on this project's 2-core
machines (Python, numpy, scipy, pydantic and rclpy imports, the DDS participant, discovery),
which is longer than a whole fast lockstep run. A served process pays that once: it keeps its
rclpy context (and so its DDS participant, already discovered by the others) and, for each
run, makes a new node from that run's ROS arguments, spins it exactly as ``main_for`` does
(:func:`quad_mpc.ros.node.run_node`, which ``main_for`` hands to :func:`serve` as its ``run``),
stops and destroys it. Everything a run computes lives in its node (the simulator, the
controller pipeline, the recorder's bag), so a served run gives the same numbers as a run in a
fresh process.

Protocol, one JSON object per line (:class:`quad_mpc.ros.process.ServedNode` speaks it):

* stdin: ``{"cmd": "run", "ros_args": [...], "log": PATH}`` starts a run (its node's
  ``--ros-args``, e.g. ``["--params-file", FILE]``; the node's output goes to ``log``),
  ``{"cmd": "stop"}`` stops the running node as SIGINT would, ``{"cmd": "quit"}`` or the end
  of stdin ends the process;
* stdout: ``{"event": "ready"}`` once, then ``{"event": "done", "code": N}`` after each run
  (N as the exit code of a one-run process: 0, 2 for bad parameters, ...).

SIGINT/SIGTERM stop the running node and end the process.
"""

from __future__ import annotations

import json
import os
import queue
import sys
import threading
from typing import Any, Callable

#: One run: (its ``--ros-args`` list, ``stopped()``) -> the run's exit code.
Run = Callable[[list[str], Callable[[], bool]], int]


class _Commands:
    """stdin lines as commands: "run" and "quit" queue up; "stop" applies at once to the last
    run asked for (``stopped(k)``: run number k was told to stop), even one not yet started."""

    def __init__(self) -> None:
        self.queue: queue.Queue = queue.Queue()
        self._asked = 0               # runs asked for so far
        self._stop_upto = 0           # every run up to this number is to stop
        threading.Thread(target=self._read, name="serve-commands", daemon=True).start()

    def stopped(self, run: int) -> bool:
        return self._stop_upto >= run

    def _read(self) -> None:
        for line in sys.stdin:
            try:
                cmd = json.loads(line)
            except ValueError:
                continue
            if not isinstance(cmd, dict):
                continue
            if cmd.get("cmd") == "stop":
                self._stop_upto = self._asked
            else:
                if cmd.get("cmd") == "run":
                    self._asked += 1
                self.queue.put(cmd)
        self._stop_upto = self._asked + 1
        self.queue.put({"cmd": "quit"})


def _redirect_output(path: str) -> None:
    """Point fds 1 and 2 (Python's prints, rcutils' log lines) at ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


def serve(run_one: Run, stop: threading.Event) -> int:
    """Serve runs (``run_one`` makes, spins and destroys one node) until told to quit or
    ``stop`` is set (a signal); rclpy is initialized. Returns 0."""
    import rclpy

    reply = os.fdopen(os.dup(1), "w", buffering=1)
    server_log = os.environ.get("QUAD_MPC_SERVE_LOG", os.devnull)

    def send(event: dict[str, Any]) -> None:
        try:
            reply.write(json.dumps(event) + "\n")
        except (BrokenPipeError, ValueError):
            stop.set()

    commands = _Commands()
    send({"event": "ready"})
    run = 0
    try:
        while not stop.is_set():
            try:
                cmd = commands.queue.get(timeout=0.1)
            except queue.Empty:
                continue
            if cmd.get("cmd") != "run":
                break
            run += 1
            _redirect_output(str(cmd.get("log") or os.devnull))
            ros_args = ["--ros-args", *[str(a) for a in cmd.get("ros_args", [])]]
            try:
                code = run_one(ros_args, lambda k=run: stop.is_set() or commands.stopped(k))
            finally:
                _redirect_output(server_log)
            send({"event": "done", "code": int(code)})
    finally:
        rclpy.try_shutdown()
    return 0


__all__ = ["serve"]
