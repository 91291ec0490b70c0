"""Write the pinned rosdistro excerpt that ``test_packaging_rosdep_keys.py`` checks against.

Run it against a git checkout (or bare clone) of ros/rosdistro whenever a package.xml or
rosdep/quad_mpc.yaml gains a key::

    python test/packaging/pin_rosdistro.py /path/to/rosdistro [--rev COMMIT]

It records, for the one revision read, only the names quad_mpc needs: each rosdep key of the
manifests with the file defining it and its Ubuntu 24.04 (noble) resolution, each ROS package
with its Jazzy release, and the names checked to be undefined there (the project source's keys
and known traps such as ``ament_python``). A whole copy of rosdistro's key lists is not kept:
an excerpt makes every new key a deliberate, reviewed re-pin.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from packaging_keys import (PINNED, PROJECT_SOURCE, all_manifest_keys,  # noqa: E402
                            load_yaml, workspace_packages)

ROSDEP_FILES = ("rosdep/base.yaml", "rosdep/python.yaml")
DISTRIBUTION_FILE = "jazzy/distribution.yaml"
#: Names recorded as well although no manifest uses them: why they are not used is the point.
ALSO = ("ament_python", "python3-pydantic")
INSTALLERS = {"apt", "pip", "source", "gem", "npm", "dnf", "yum", "homebrew", "pacman"}
OS, CODENAME = "ubuntu", "noble"


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                          text=True).stdout


def resolve(rule, codename: str = CODENAME) -> dict | None:
    """Resolve one OS's rosdep rule for ``codename`` as rosdep does (installer -> packages).

    Parameters
    ----------
    rule : list, dict or None
        The value under the OS name in a rosdep YAML entry: a package list (default
        installer, apt on Ubuntu), a mapping of codenames (or ``'*'``) to rules, or a mapping
        of installer names to a package list or to ``{"packages": [...]}``.
    codename : str
        The OS version to resolve for.

    Returns
    -------
    dict or None
        ``{installer: [packages]}``, or None where the rule leaves the codename unresolved.
    """
    if rule is None:
        return None
    if isinstance(rule, list):
        return {"apt": list(rule)}
    if set(rule) & INSTALLERS:
        out = {}
        for installer, value in rule.items():
            out[installer] = list(value["packages"] if isinstance(value, dict) else value)
        return out
    if codename in rule:
        return resolve(rule[codename], codename)
    return resolve(rule["*"], codename) if "*" in rule else None


def pin(repo: Path, rev: str) -> dict:
    """The excerpt of rosdistro at ``rev`` for this repository's names (see the module doc)."""
    commit = _git(repo, "rev-parse", rev).strip()
    date = _git(repo, "show", "-s", "--format=%cI", commit).strip()
    rosdep = {name: yaml.safe_load(_git(repo, "show", f"{commit}:{name}"))
              for name in ROSDEP_FILES}
    distribution = yaml.safe_load(_git(repo, "show", f"{commit}:{DISTRIBUTION_FILE}"))
    released = {}
    for repo_name, entry in distribution["repositories"].items():
        release = entry.get("release")
        if release:
            for package in release.get("packages", [repo_name]):
                released[package] = {"repository": repo_name, "release": release.get("version")}

    names = ((all_manifest_keys() - workspace_packages()) | set(load_yaml(PROJECT_SOURCE))
             | set(ALSO))
    rosdep_keys, ros_packages, undefined = {}, {}, []
    for name in sorted(names):
        source = next((f for f, keys in rosdep.items() if name in keys), None)
        if source is not None:
            rosdep_keys[name] = {"file": source,
                                 f"{OS}_{CODENAME}": resolve(rosdep[source][name].get(OS))}
        elif name in released:
            ros_packages[name] = released[name]
        else:
            undefined.append(name)
    return {
        "rosdistro": {"repository": "ros/rosdistro", "commit": commit, "commit_date": date,
                      "files": [*ROSDEP_FILES, DISTRIBUTION_FILE]},
        "rosdep_keys": rosdep_keys,
        "ros_packages": ros_packages,
        "undefined": undefined,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rosdistro", type=Path, help="git checkout or bare clone of rosdistro")
    parser.add_argument("--rev", default="HEAD", help="revision to read (default HEAD)")
    parser.add_argument("--out", type=Path, default=PINNED, help=f"default {PINNED}")
    args = parser.parse_args(argv)
    data = pin(args.rosdistro, args.rev)
    header = ("# Excerpt of ros/rosdistro at the commit below, for quad_mpc's rosdep keys only.\n"
              "# Written by test/packaging/pin_rosdistro.py; do not edit by hand.\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(header + yaml.safe_dump(data, sort_keys=False, width=99),
                        encoding="utf-8")
    print(f"wrote {args.out}: {len(data['rosdep_keys'])} rosdep keys, "
          f"{len(data['ros_packages'])} ROS packages, {len(data['undefined'])} undefined names")
    return 0


if __name__ == "__main__":
    sys.exit(main())
