"""The ROS line: only ``quad_mpc.ros`` (and ``quad_mpc.testing``, the pytest plugin on top of
it) imports rclpy or message packages.

Checked twice: statically (no module outside ``quad_mpc/ros`` names rclpy, a message package or,
outside the ``tools`` applications, ``quad_mpc.ros``) and dynamically (importing every core module
in a fresh interpreter loads none of them).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROS_ROOTS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "rosgraph_msgs", "std_msgs",
             "geometry_msgs", "nav_msgs", "sensor_msgs", "quad_msgs")


def _core_modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in ("quad_mpc", "quad_sim"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT)
            if rel.parts[:2] in (("quad_mpc", "ros"), ("quad_mpc", "testing")):
                continue
            name = ".".join(rel.with_suffix("").parts)
            out.append((name.removesuffix(".__init__"), path))
    return out


def _imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_core_sources_do_not_name_ros_packages():
    offenders = []
    for name, path in _core_modules():
        for imp in _imported(path):
            root = imp.split(".")[0]
            is_tool = name.startswith("quad_mpc.tools.")
            if root in ROS_ROOTS or (imp.startswith("quad_mpc.ros") and not is_tool):
                offenders.append(f"{name} imports {imp}")
    assert not offenders, offenders
    assert len(_core_modules()) > 20   # the walk found the tree


def test_importing_the_core_loads_no_ros_module():
    names = [name for name, _ in _core_modules() if not name.endswith("__main__")]
    code = ("import importlib, json, sys\n"
            f"for n in {names!r}: importlib.import_module(n)\n"
            f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            f"{ROS_ROOTS!r} or m.startswith('quad_mpc.ros'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []
