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

#: Import name -> the extra of setup.py (``EXTRAS``) that installs it: an optional feature's
#: package. The core install (the nodes, the hover MPC, bags, analysis, Table 2) needs none.
EXTRA_OF = {"casadi": "ltv-nmpc", "numba": "compiled", "dask": "campaigns",
            "distributed": "campaigns", "pyarrow": "campaigns", "foxglove": "viewer"}

#: The install step a user of each path takes.
INSTALL = ("install it: `rosdep install --from-paths src --ignore-src -y` in a ROS workspace "
           "(with the project's rosdep source, see the README), or `pip install -r "
           "requirements.txt`; in this repository `scripts/bootstrap.sh` does it")


def missing_message(prog: str, exc: ModuleNotFoundError) -> str:
    """The one line for ``exc`` raised while ``prog`` loaded or ran."""
    top = (exc.name or "").split(".")[0] or str(exc)
    name = DISTRIBUTIONS.get(top, top)
    if top in EXTRA_OF:
        return (f"{prog}: missing Python package {name!r} (import {exc.name!r}) of the "
                f"{EXTRA_OF[top]!r} extra: install it, e.g. `pip install -c constraints.txt "
                f"{name}`, or every extra with `scripts/bootstrap.sh`")
    return f"{prog}: missing Python package {name!r} (import {exc.name!r}); {INSTALL}"


def missing_extra(exc: ModuleNotFoundError) -> str | None:
    """The extra whose package ``exc`` did not find (None: not an optional feature's)."""
    return EXTRA_OF.get((exc.name or "").split(".")[0])


def load_main(prog: str, module: str, attribute: str = "main") -> Callable[[], int] | int:
    """``module.attribute``, or exit code 1 after the one line if a dependency is missing."""
    try:
        return getattr(importlib.import_module(module), attribute)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] in ("quad_mpc", "quad_sim"):
            raise   # a broken installation of this package itself, not a dependency
        print(missing_message(prog, exc), file=sys.stderr)
        return 1
