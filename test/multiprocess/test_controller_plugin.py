"""A controller in a package of its own (examples/quad_mpc_example_controller): installed
into a temporary target directory (not the shared environment), found by its entry point,
flown through the ROS graph, with the same numbers as in process. No project file names it."""

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import compute, evaluate
from quad_mpc.bag import BagReader
from quad_mpc.ros import launch
from quad_mpc.scenario import Scenario

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "quad_mpc_example_controller"


@pytest.fixture
def installed_example(tmp_path, monkeypatch):
    """The example installed with pip into ``tmp_path/site`` (removed with tmp_path), on
    PYTHONPATH for this process and the node processes it starts. pip builds a copy of the
    example (its build leaves files beside the sources) without reaching any index."""
    source, target = tmp_path / "src", tmp_path / "site"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info",
                                                                   "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-index", "--no-build-isolation", "--target", str(target),
                    str(source)], check=True, cwd=tmp_path, timeout=300)
    monkeypatch.syspath_prepend(str(target))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(target), *filter(None, [os.environ.get("PYTHONPATH")])]))
    importlib.invalidate_caches()
    yield target
    sys.modules.pop("quad_mpc_example_controller", None)


def test_example_plugin_flies_through_the_ros_graph(installed_example, tmp_path):
    from quad_mpc.controllers import installed, load

    assert "example_pd" in installed()
    assert Path(load("example_pd").__module__.split(".")[0]).name == \
        "quad_mpc_example_controller"
    m = Scenario.load("circle").to_mapping()
    m.update(name="circle_example_pd", duration=3.0)
    m["controller"] = {"preset": "fast", "name": "example_pd",
                       "settings": {"position_gain": 1.2}}
    scenario = Scenario.from_mapping(m)
    run = launch.run_ros(scenario, tmp_path / "bag", timeout=180)
    assert run.ok, run.exit_codes
    reader = BagReader(run.bag_dir)
    assert reader.counts["/quad/control"] >= scenario.n_steps
    ros = compute(run.bag_dir).to_json()["tracking"]
    local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
    for ax in "xyz":
        assert abs(ros[ax]["rmse"] - local[ax]["rmse"]) <= 1e-9, (ax, ros[ax], local[ax])
    assert ros["xyz"]["rmse"] < 0.1
    assert np.isfinite(ros["xyz"]["rmse"])
