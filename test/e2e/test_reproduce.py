"""End to end: a shortened scenario through the four node processes (lockstep) leaves a
readable bag whose offline RMSE equals the in-process run's, and the paper's claims hold."""

import json

import numpy as np
import pytest

from quad_mpc import closed_loop, metrics
from quad_mpc.analysis import evaluate
from quad_mpc.bag import BagReader
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

pytestmark = pytest.mark.e2e


def _short(name, preset, disturbance, duration):
    return reproduce._variant(Scenario.load(name), f"{name}_{preset}_e2e", preset, disturbance,
                              duration=duration)


@pytest.mark.parametrize("preset,duration", [("fast", 4.0), ("paper", 10.0)])
def test_ros_run_equals_in_process(fly, preset, duration):
    scenario = _short("circle", preset, 0.1, duration)
    flight = fly(scenario, timeout=180)
    assert not flight.error and flight.exit_codes, flight.error
    reader = BagReader(flight.bag)
    assert not reader.truncated
    steps = scenario.n_steps
    chunks = round(scenario.control_period / scenario.output_dt)
    assert reader.counts["/quad/state"] == steps * chunks + 1      # nothing lost
    assert reader.counts["/quad/measurement"] == steps
    config = json.loads(reader.metadata["run_config"]["run_config"]) \
        if "run_config" in reader.metadata.get("run_config", {}) else None
    assert config is None or config["scenario"]["name"] == scenario.name
    ros = flight.metrics["tracking"]                        # the bag's offline analysis
    local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]    # the same evaluation
    for ax in "xyz":
        assert abs(ros[ax]["rmse"] - local[ax]["rmse"]) <= 1e-9, (ax, ros[ax], local[ax])
    # And the run actually tracked: not a trivially equal pair of failures.
    assert ros["xyz"]["rmse"] < 0.5


@pytest.mark.parametrize("traj", reproduce.TRAJECTORIES)
@pytest.mark.parametrize("dist", [0.0, 0.1])
def test_paper_configuration_tracks_under_five_percent(traj, dist):
    """The paper's claim (Table 2 < 5 %), with RMSE / range(reference) for the normalization."""
    base = Scenario.load(traj)
    paper = closed_loop.run(reproduce._variant(base, "p", "paper", dist))
    fast = closed_loop.run(reproduce._variant(base, "f", "fast", dist))
    assert not paper.error and not fast.error
    tp = metrics.tracking_metrics(paper.t, paper.states[:, :3], paper.reference_positions())
    tf = metrics.tracking_metrics(fast.t, fast.states[:, :3], fast.reference_positions())
    for ax in "xyz":
        if tp[ax]["nrmse_range_pct"] is not None:
            assert tp[ax]["nrmse_range_pct"] < 5.0, (traj, dist, ax, tp[ax])
        assert tf[ax]["rmse"] < tp[ax]["rmse"], (traj, dist, ax, tf[ax], tp[ax])
    assert tf["xyz"]["rmse"] < tp["xyz"]["rmse"], (traj, dist, tf["xyz"], tp["xyz"])


def test_scenario_files_are_validated(tmp_path):
    from quad_sim.errors import ConfigError

    bad = tmp_path / "bad.yaml"
    for text, match in (("name: x\nbogus: 1\n", "unknown key"),
                        ("name: x\nduration: -1\n", "duration"),
                        ("name: x\nplant: {initial_state: [1, 2]}\n", "initial_state"),
                        ("name: x\ncontroller: {preset: nope}\n", "unknown controller preset"),
                        ("name: x\ncontroller: {mpc: {N: 1, M: 5}}\n", "M"),
                        ("name: x\ntrajectory: {type: spiral}\n", "spiral")):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=match):
            Scenario.load(bad)
    assert np.isfinite(Scenario.load("circle").duration)
