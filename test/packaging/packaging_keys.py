"""The rosdep keys of the repository's package.xml files, and the pinned rosdistro excerpt.

Shared by ``test_packaging_rosdep_keys.py`` and ``pin_rosdistro.py`` (which writes the excerpt),
so both read the manifests the same way: with catkin_pkg, the parser colcon and rosdep use.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[2]
#: Every package manifest in the repository (colcon builds them; rosdep reads them).
MANIFESTS = (ROOT / "package.xml", ROOT / "quad_msgs" / "package.xml",
             ROOT / "tf2_msgs" / "package.xml")
#: The project's own rosdep source (keys rosdistro lacks).
PROJECT_SOURCE = ROOT / "rosdep" / "quad_mpc.yaml"
#: The excerpt of ros/rosdistro the keys are checked against, with its revision.
PINNED = Path(__file__).resolve().parent / "data" / "rosdistro_jazzy_keys.yaml"
#: The dependency kinds rosdep resolves (``rosdep install`` takes all of them by default).
DEPENDENCY_KINDS = ("buildtool_depends", "build_depends", "build_export_depends",
                    "buildtool_export_depends", "exec_depends", "test_depends", "doc_depends")


def workspace_packages() -> set[str]:
    """Names of the packages in this repository (``rosdep install --ignore-src`` skips them)."""
    return {parse_package(path).name for path in MANIFESTS}


def manifest_keys() -> dict[str, set[str]]:
    """Every rosdep key each manifest declares, by manifest path relative to the repo root.

    Returns
    -------
    dict of str to set of str
        ``{"package.xml": {"rclpy", ...}, "quad_msgs/package.xml": {...}}``; ``<depend>`` is
        expanded by catkin_pkg into the build, build-export and exec kinds.
    """
    keys = {}
    for path in MANIFESTS:
        package = parse_package(path)
        keys[str(path.relative_to(ROOT))] = {
            dep.name for kind in DEPENDENCY_KINDS for dep in getattr(package, kind)}
    return keys


def all_manifest_keys() -> set[str]:
    """The union of :func:`manifest_keys` over the manifests."""
    return set().union(*manifest_keys().values())


def load_yaml(path: Path) -> dict:
    """Parse a YAML file (the project source or the pinned excerpt) into a dict."""
    with path.open(encoding="utf-8") as stream:
        return yaml.safe_load(stream) or {}
