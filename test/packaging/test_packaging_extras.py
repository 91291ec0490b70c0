"""Dependencies by purpose: setup.py's core and extras, package.xml's keys (the extras' under
a ``QUAD_MPC_CORE_ONLY`` condition, the tests' as test_depend), requirements.txt (everything)
and quad_mpc.deps (which extra a missing package belongs to) say the same."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

from catkin_pkg.package import parse_package

from quad_mpc.deps import DISTRIBUTIONS, EXTRA_OF

ROOT = Path(__file__).resolve().parents[2]


def setup_lists() -> tuple[list[str], dict[str, list[str]]]:
    """setup.py's ``CORE`` and ``EXTRAS``, read without running setup.py."""
    found = {}
    for node in ast.parse((ROOT / "setup.py").read_text()).body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            if node.targets[0].id in ("CORE", "EXTRAS"):
                found[node.targets[0].id] = ast.literal_eval(node.value)
    return found["CORE"], found["EXTRAS"]


def _pip_name(key: str) -> str:
    """PyPI name of a rosdep key of package.xml (python3-<name>[-pip], two exceptions)."""
    name = re.sub(r"^python3-|-pip$", "", key)
    return {"yaml": "pyyaml", "pydantic2": "pydantic"}.get(name, name)


def _import_name(distribution: str) -> str:
    names = {d.split(" ")[0]: i for i, d in DISTRIBUTIONS.items()}
    return names.get(distribution, distribution)


def test_deps_names_the_extra_of_every_optional_package():
    _, extras = setup_lists()
    expected = {_import_name(p): extra for extra, packages in extras.items() if extra != "test"
                for p in packages}
    assert EXTRA_OF == expected


def test_requirements_txt_installs_the_core_and_every_extra():
    core, extras = setup_lists()
    listed = {re.split(r"[\s\[<>=!~;#]", line.strip(), maxsplit=1)[0].lower()
              for line in (ROOT / "requirements.txt").read_text().splitlines()}
    wanted = set(core) | {p for packages in extras.values() for p in packages}
    assert wanted - listed == set()


def test_package_xml_declares_the_same_split():
    core, extras = setup_lists()
    package = parse_package(ROOT / "package.xml")
    optional = {_pip_name(d.name) for d in package.exec_depends
                if d.condition == "$QUAD_MPC_CORE_ONLY != 1"}
    assert optional == {p for extra, packages in extras.items() if extra != "test"
                        for p in packages}
    assert {_pip_name(d.name) for d in package.test_depends} == set(extras["test"])
    unconditional = {_pip_name(d.name) for d in package.exec_depends if not d.condition}
    assert set(core) - {"matplotlib", "numpy", "scipy", "rich"} <= unconditional
    assert {"python3-matplotlib", "python3-numpy", "python3-scipy", "python3-rich"} <= {
        d.name for d in package.exec_depends if not d.condition}
    package.evaluate_conditions({"QUAD_MPC_CORE_ONLY": "1"})
    skipped = {_pip_name(d.name) for d in package.exec_depends if not d.evaluated_condition}
    assert skipped == optional


def test_a_missing_extra_is_one_line_naming_it(tmp_path):
    # foxglove made unimportable, as on a core install: viewer_node says which extra.
    (tmp_path / "foxglove").mkdir()
    (tmp_path / "foxglove" / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'foxglove'\", name='foxglove')\n")
    code = ("import sys; sys.path.insert(0, %r); from quad_mpc.ros.entry import viewer_node; "
            "sys.argv = ['viewer_node']; sys.exit(viewer_node())" % str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 1, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "'viewer' extra" in lines[0] and "foxglove-sdk" in lines[0]
