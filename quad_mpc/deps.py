"""A missing third-party package: one line naming it and the install step, not a traceback.

On a full ROS install the Python dependencies come from rosdep (rosdistro's keys and the
project's own source, ``rosdep/quad_mpc.yaml``); in this repository from ``requirements.txt``.
An executable that cannot import one of them would otherwise end in an ImportError traceback
from deep inside a node module.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable

#: Import name -> distribution name, where they differ.
DISTRIBUTIONS = {
    "yaml": "pyyaml", "foxglove": "foxglove-sdk", "mcap_ros2": "mcap-ros2-support",
    "rclpy": "ros-jazzy-rclpy (or ROS 2 Jazzy itself)", "quad_msgs": "quad_msgs (this "
    "workspace: build it with colcon and source install/setup.bash)",
}

#: The install step a user of each path takes.
INSTALL = ("install it: `rosdep install --from-paths src --ignore-src -y` in a ROS workspace "
           "(with the project's rosdep source, see the README), or `pip install -r "
           "requirements.txt`; in this repository `scripts/bootstrap.sh` does it")


def missing_message(prog: str, exc: ModuleNotFoundError) -> str:
    """The one line for ``exc`` raised while ``prog`` loaded."""
    top = (exc.name or "").split(".")[0] or str(exc)
    name = DISTRIBUTIONS.get(top, top)
    return f"{prog}: missing Python package {name!r} (import {exc.name!r}); {INSTALL}"


def load_main(prog: str, module: str, attribute: str = "main") -> Callable[[], int] | int:
    """``module.attribute``, or exit code 1 after the one line if a dependency is missing."""
    try:
        return getattr(importlib.import_module(module), attribute)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] in ("quad_mpc", "quad_sim"):
            raise   # a broken installation of this package itself, not a dependency
        print(missing_message(prog, exc), file=sys.stderr)
        return 1
