"""Helpers for tests that use the ROS 2 runtime (contexts, executables, processes, spinning):
the package's own harness, plus ``ros2 run``-style resolution returning a string."""

from __future__ import annotations

from quad_mpc.ros import process
from quad_mpc.ros.harness import Proc, ros_context, spin_until, wait_for_graph

__all__ = ["Proc", "executable", "ros_context", "spin_until", "wait_for_graph"]


def executable(name: str, package: str = "quad_mpc") -> str:
    """Resolve an executable the way ``ros2 run`` does: ament index prefix + lib/<pkg>/<exe>."""
    return str(process.executable(name, package))
