"""Console-script entry points of the node executables (what ``ros2 run`` starts).

Each blocks SIGINT and SIGTERM *before* the node module (and so rclpy) is imported: loading
rclpy's extension starts threads, and a thread that accepts these signals can take a Ctrl-C
while OSQP has its own SIGINT handler installed during a solve, which then swallows it (the
node would keep running). Blocked everywhere, the signals wait for the one thread that
``main_for`` starts to take them with ``sigwait``; a signal that arrives while the node is still
importing stays pending and stops it as soon as it is up.
"""

from __future__ import annotations

import importlib
import signal

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def _run(module: str) -> int:
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    return importlib.import_module(f"quad_mpc.ros.nodes.{module}").main()


def sim_node() -> int:
    """``sim_node``: the plant simulator."""
    return _run("sim_node")


def mpc_node() -> int:
    """``mpc_node``: estimator and MPC."""
    return _run("mpc_node")


def reference_node() -> int:
    """``reference_node``: the trajectory publisher."""
    return _run("reference_node")


def recorder_node() -> int:
    """``recorder_node``: the MCAP recorder."""
    return _run("recorder_node")


def viewer_node() -> int:
    """``viewer_node``: the live view over the Foxglove WebSocket protocol."""
    return _run("viewer_node")
