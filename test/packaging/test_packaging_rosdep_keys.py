"""rosdep keys of package.xml and quad_msgs/package.xml resolve on Ubuntu 24.04 / Jazzy.

``rosdep install --from-paths src --ignore-src`` stops at the first key it cannot locate, so
every key must be a workspace package, a ROS package Jazzy releases, a key of rosdistro's
rosdep/base.yaml or rosdep/python.yaml (the pinned excerpt in data/, with its commit), or a key
of the project's own source rosdep/quad_mpc.yaml. The project source must not redefine a
rosdistro key (rosdistro's source is listed first, so ours would be silently ignored).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

sys.path.insert(0, str(Path(__file__).resolve().parent))
from packaging_keys import (MANIFESTS, PINNED, PROJECT_SOURCE, ROOT,  # noqa: E402
                            all_manifest_keys, load_yaml, manifest_keys, workspace_packages)
from pin_rosdistro import resolve  # noqa: E402

PIN = load_yaml(PINNED)
PROJECT = load_yaml(PROJECT_SOURCE)
DECLARED = sorted((manifest, key) for manifest, keys in manifest_keys().items() for key in keys)
#: requirements.txt entries that are no rosdep key of the package: the ROS 2 wheels stand in
#: for the ROS packages a full install has, and colcon builds the workspace.
NOT_A_PACKAGE_DEPENDENCY = re.compile(r"^(ros-jazzy-.*|colcon-common-extensions)$")
#: PyPI names whose Debian/Ubuntu package is not python3-<name>.
APT_NAME = {"pyyaml": "python3-yaml"}


def _noble(key: str) -> dict | None:
    if key in PIN["rosdep_keys"]:
        return PIN["rosdep_keys"][key]["ubuntu_noble"]
    return resolve(PROJECT[key].get("ubuntu"))


def test_pin_names_its_rosdistro_revision():
    meta = PIN["rosdistro"]
    assert meta["repository"] == "ros/rosdistro"
    assert re.fullmatch(r"[0-9a-f]{40}", meta["commit"]), meta
    assert {"rosdep/base.yaml", "rosdep/python.yaml", "jazzy/distribution.yaml"} <= set(
        meta["files"])


@pytest.mark.parametrize("manifest,key", DECLARED, ids=[f"{m}:{k}" for m, k in DECLARED])
def test_every_declared_key_is_defined(manifest, key):
    known = (workspace_packages() | set(PIN["ros_packages"]) | set(PIN["rosdep_keys"])
             | set(PROJECT))
    assert key in known, (
        f"{manifest} declares '{key}', which rosdistro (pinned at {PIN['rosdistro']['commit']}) "
        f"does not define and {PROJECT_SOURCE.relative_to(ROOT)} does not either: use a "
        "rosdistro key, or add it to the project source and re-pin with "
        "test/packaging/pin_rosdistro.py")


def test_every_declared_rosdep_key_resolves_on_ubuntu_noble():
    unresolved = [k for k in sorted(all_manifest_keys())
                  if (k in PIN["rosdep_keys"] or k in PROJECT) and not _noble(k)]
    assert not unresolved, f"no Ubuntu 24.04 (noble) rule for {unresolved}"


def test_project_source_keys_are_ones_rosdistro_lacks_and_are_used():
    assert PROJECT, f"{PROJECT_SOURCE} defines no key"
    assert not set(PROJECT) & (set(PIN["rosdep_keys"]) | set(PIN["ros_packages"])), (
        "the project source redefines a rosdistro key; rosdistro's definition would win")
    assert set(PROJECT) <= set(PIN["undefined"]), (
        "re-pin: the excerpt does not record that rosdistro lacks "
        f"{sorted(set(PROJECT) - set(PIN['undefined']))}")
    unused = set(PROJECT) - all_manifest_keys()
    assert not unused, f"{PROJECT_SOURCE.name} defines keys no package.xml uses: {unused}"


@pytest.mark.parametrize("key", sorted(PROJECT))
def test_project_key_follows_rosdistro_naming(key):
    rule = _noble(key)
    assert rule, f"{key}: no rule for Ubuntu noble"
    installers = set(rule)
    if key.endswith("-pip"):
        assert installers == {"pip"}, f"{key} is named as a pip key but installs with {rule}"
    else:
        assert installers == {"apt"}, f"{key} is named as an apt key but installs with {rule}"
    assert all(rule.values()), f"{key}: empty package list {rule}"


def test_ament_python_is_a_build_type_not_a_dependency():
    package = parse_package(MANIFESTS[0])
    assert package.get_build_type() == "ament_python"
    assert "ament_python" in PIN["undefined"]
    assert "ament_python" not in all_manifest_keys()


def _requirement_names() -> list[str]:
    names = []
    for line in (ROOT / "requirements.txt").read_text(encoding="utf-8").splitlines():
        name = re.split(r"[\s\[<>=!~;#]", line.strip(), maxsplit=1)[0].lower()
        if name and not NOT_A_PACKAGE_DEPENDENCY.match(name):
            names.append(name)
    return names


@pytest.mark.parametrize("requirement", _requirement_names())
def test_every_python_requirement_has_a_rosdep_key(requirement):
    """A dependency added to requirements.txt (the venv path) needs its key for a full install."""
    provided = set()
    for key in all_manifest_keys():
        rule = _noble(key) if (key in PIN["rosdep_keys"] or key in PROJECT) else None
        for installer, packages in (rule or {}).items():
            for package in packages:
                name = re.split(r"[<>=!~]", package, maxsplit=1)[0].lower()
                provided.add(name if installer == "pip" else f"apt:{name}")
    apt = APT_NAME.get(requirement, f"python3-{requirement}")
    assert requirement in provided or f"apt:{apt}" in provided, (
        f"requirements.txt has '{requirement}' but no package.xml key installs it on Ubuntu "
        "24.04 (pip or apt): add a rosdistro key, or one to rosdep/quad_mpc.yaml")
