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


FAULTY = '''
import numpy as np
from quad_mpc.controllers import StateFeedbackController


class Faulty(StateFeedbackController):
    """Hover thrust, but every 10th step (k = 5, 15, ...) raises or returns NaN."""

    def control(self, t, x_hat, d_hat, reference):
        k = round(t / self.Ts)
        if k % 20 == 5:
            raise RuntimeError("deliberate fault")
        if k % 20 == 15:
            return np.array([np.nan, 0.0, 0.0, 0.0])
        return np.array([self.vehicle.hover_thrust, 0.0, 0.0, 0.0])
'''


@pytest.fixture
def faulty_plugin(tmp_path, monkeypatch):
    """A one-module distribution with its entry point, written by hand (no build)."""
    site = tmp_path / "faulty_site"
    info = site / "quad_mpc_faulty-0.0.dist-info"
    info.mkdir(parents=True)
    (site / "quad_mpc_faulty.py").write_text(FAULTY)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: quad-mpc-faulty\n"
                                   "Version: 0.0\n")
    (info / "entry_points.txt").write_text("[quad_mpc.controllers]\n"
                                           "faulty = quad_mpc_faulty:Faulty\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(site), *filter(None, [os.environ.get("PYTHONPATH")])]))
    importlib.invalidate_caches()
    yield site
    sys.modules.pop("quad_mpc_faulty", None)


def test_a_faulty_plugin_gets_the_safe_command_and_the_run_goes_on(faulty_plugin, tmp_path):
    m = Scenario.load("step").to_mapping()
    m.update(name="step_faulty", duration=2.0)
    m["controller"] = {"preset": "fast", "name": "faulty"}
    m["plant"]["initial_state"] = [0.0, 0.0, -1.0] + [0.0] * 9
    m["trajectory"] = {"type": "setpoint", "position": [0.0, 0.0, -1.0]}
    scenario = Scenario.from_mapping(m)
    run = launch.run_ros(scenario, tmp_path / "bag", timeout=180)
    assert run.ok, run.exit_codes               # lockstep: every step answered
    reader = BagReader(run.bag_dir)
    assert reader.counts["/quad/control"] >= scenario.n_steps
    solver = compute(run.bag_dir).to_json()["solver"]
    faults = sum(1 for k in range(scenario.n_steps) if k % 20 in (5, 15))
    assert solver["mode_counts"].get("invalid_input") == faults, solver
    local = closed_loop.run(scenario)
    assert [s for s in local.status.solver_status].count("controller_fault") == faults
    assert np.isfinite(local.controls).all()
