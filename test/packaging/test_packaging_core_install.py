"""The core install alone flies a run through the ROS graph.

A fresh virtual environment (``python -m venv``, under the test's tmp_path) gets the core: the
closure of requirements.txt without setup.py's extras (the ROS 2 wheels, the build tools and
setup.py's ``CORE``, with everything they require). Each of those distributions is installed by
linking the files of its ``RECORD`` from the project environment, where the same pinned
versions are installed: nothing is downloaded, and the new environment holds nothing else (no
CasADi, numba, Dask, pyarrow or Foxglove). Its Python then runs sim_node, mpc_node,
reference_node and recorder_node as separate processes on a 1 s circle (hover MPC, the fast
preset) and analyses the bag; its RMSE must equal the in-process run's (to 1e-9 m, as in
test/e2e/test_reproduce.py), and no extra may have been imported.
"""

from __future__ import annotations

import importlib.metadata as metadata
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from test_packaging_extras import setup_lists

pytestmark = pytest.mark.multiprocess

ROOT = Path(__file__).resolve().parents[2]
#: Import names of the extras' packages (none may load on the core install).
OPTIONAL_MODULES = ("casadi", "numba", "dask", "distributed", "pyarrow", "foxglove")

FLIGHT = """
import json, sys
from pathlib import Path
from quad_mpc import closed_loop
from quad_mpc.analysis import compute, evaluate
from quad_mpc.ros import launch
from quad_mpc.scenario import Scenario
from quad_mpc.tools.reproduce.cases import variant

scenario = variant(Scenario.load("circle"), "core_install", "fast", 0.1, duration=1.0)
run = launch.run_ros(scenario, Path(sys.argv[1]), timeout=240)
ros = compute(run.bag_dir).to_json()["tracking"] if run.ok else None
local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
diff = max(abs(ros[a]["rmse"] - local[a]["rmse"]) for a in "xyz") if ros else None
print(json.dumps({"ok": run.ok, "codes": run.exit_codes, "diff": diff,
                  "rmse": ros["xyz"]["rmse"] if ros else None,
                  "loaded": sorted(m for m in sys.modules if m.split(".")[0] in %r)}))
""" % (OPTIONAL_MODULES,)


def core_distributions() -> dict[str, metadata.Distribution]:
    """{name: installed distribution} of the closure of requirements.txt minus the extras."""
    _, extras = setup_lists()
    optional = {canonicalize_name(p) for packages in extras.values() for p in packages}
    todo = [Requirement(line.split("#")[0].strip())
            for line in (ROOT / "requirements.txt").read_text().splitlines()
            if line.split("#")[0].strip()]
    todo = [r for r in todo if canonicalize_name(r.name) not in optional]
    found: dict[str, metadata.Distribution] = {}
    wanted_extras: dict[str, set[str]] = {}
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        if name in found and set(req.extras) <= wanted_extras[name]:
            continue
        wanted_extras[name] = wanted_extras.get(name, set()) | set(req.extras)
        found[name] = dist = metadata.distribution(req.name)
        for text in dist.requires or []:
            sub = Requirement(text)
            if sub.marker is None or any(sub.marker.evaluate({"extra": e})
                                         for e in ("", *wanted_extras[name])):
                todo.append(sub)
    return found


def link_install(dists: dict[str, metadata.Distribution], venv: Path) -> int:
    """Link every file of ``dists`` into ``venv`` at its place; the number of files."""
    site = venv / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    count = 0
    for dist in dists.values():
        base = Path(dist.locate_file(""))
        for rel in dist.files or []:
            source = (base / rel).resolve()
            target = Path(os.path.normpath(site / rel))
            if not source.is_file() or target.exists() or venv not in target.parents:
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            target.symlink_to(source)
            count += 1
    return count


def core_environment(venv: Path, prefix: Path) -> dict[str, str]:
    """env.sh's environment with the project venv swapped for ``venv``, and ``prefix`` (the
    node executables on ``venv``'s Python) first in the ament index."""
    out = subprocess.run(["bash", "-c", "source env.sh >/dev/null && env -0"], cwd=ROOT,
                         capture_output=True, check=True, timeout=60).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    project = [str(ROOT / ".venv"), str((ROOT / ".venv").resolve())]
    for key, value in env.items():
        for old in project:
            value = value.replace(old, str(venv))
        env[key] = value
    env["AMENT_PREFIX_PATH"] = f"{prefix}:{env['AMENT_PREFIX_PATH']}"
    env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    env.pop("PYTHONHOME", None)
    return env


def executables_on(python: Path, prefix: Path) -> None:
    """``prefix``: quad_mpc's ament-index marker, share dir and executables, the executables'
    first line naming ``python`` (colcon wrote the project venv's)."""
    install = ROOT / "install" / "quad_mpc"
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / "quad_mpc"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    (prefix / "share" / "quad_mpc").symlink_to(install / "share" / "quad_mpc")
    (prefix / "lib" / "quad_mpc").mkdir(parents=True)
    for exe in (install / "lib" / "quad_mpc").iterdir():
        text = exe.read_text().split("\n", 1)[1]
        target = prefix / "lib" / "quad_mpc" / exe.name
        target.write_text(f"#!{python}\n{text}")
        target.chmod(0o755)


def test_the_core_install_alone_flies_a_run_through_the_graph(tmp_path):
    dists = core_distributions()
    assert not {canonicalize_name(p) for extra, packages in setup_lists()[1].items()
                if extra != "test" for p in packages} & set(dists)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    assert link_install(dists, venv) > 1000
    python = venv / "bin" / "python"
    executables_on(python, tmp_path / "prefix")
    env = core_environment(venv, tmp_path / "prefix")

    missing = subprocess.run([str(python), "-c", "import casadi"], env=env,
                             capture_output=True, text=True, timeout=60)
    assert "No module named 'casadi'" in missing.stderr       # the extras are not there
    ltv = subprocess.run(
        [str(python), "-c", "from quad_mpc.mpc.symbolic import casadi_module; casadi_module()"],
        env=env, capture_output=True, text=True, timeout=60)
    assert "the 'ltv-nmpc' extra" in ltv.stderr.strip().splitlines()[-1]

    flight = subprocess.run([str(python), "-c", FLIGHT, str(tmp_path / "bag")], env=env,
                            cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert flight.returncode == 0, flight.stderr[-3000:]
    result = json.loads(flight.stdout.strip().splitlines()[-1])
    assert result["ok"], result["codes"]
    assert result["diff"] <= 1e-9 and result["rmse"] < 0.5, result   # it tracked, as in-process
    assert result["loaded"] == []
