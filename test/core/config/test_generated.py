"""Files generated from the schema stay in sync with it, and the ROS parameter mapping round
trips: node schema -> parameters -> schema, and preset -> params file -> node parameters."""

from __future__ import annotations

import pytest
import yaml

from quad_sim.config.base import validate
from quad_mpc.config.generate import PRESETS, generated_files, ros_params
from quad_mpc.config.nodes import NODES, MpcNodeParams, ReferenceNodeParams, SimNodeParams
from quad_mpc.config.params import flatten, parameters, unflatten
from quad_mpc.config.files import load_preset
from quad_mpc.scenario import Scenario
from quad_mpc.ros.launch import node_models


@pytest.mark.parametrize("path", sorted(generated_files(), key=str), ids=lambda p: p.name)
def test_generated_file_is_in_sync(path):
    assert path.read_text() == generated_files()[path], (
        f"{path} is stale: run `python -m quad_mpc.config --write`")


@pytest.mark.parametrize("preset", PRESETS)
def test_params_file_round_trip_per_preset(preset):
    """A shipped params file, read as the nodes read it, gives back the preset exactly."""
    from quad_mpc.config.generate import ROOT

    data = yaml.safe_load((ROOT / "config" / "ros" / f"{preset}.yaml").read_text())
    assert data == ros_params(preset)
    values = data["/**"]["ros__parameters"]
    declared = {p.name: p.default for p in flatten(MpcNodeParams) if not p.dynamic}
    declared.update({k: v for k, v in values.items() if k in declared})
    node = validate(MpcNodeParams, unflatten(declared, MpcNodeParams))
    expected = load_preset(preset)
    assert node.mpc == validate(type(node.mpc), expected["mpc"])
    assert node.estimator == validate(type(node.estimator), expected["estimator"])
    assert values["control_period"] == node.mpc.Ts
    sim = {p.name for p in flatten(SimNodeParams)}
    others = set().union(*({p.name for p in flatten(s.schema)} for s in NODES.values()))
    assert set(values) <= others and "control_period" in sim


@pytest.mark.parametrize("name", ["circle", "yawed_step"])
def test_node_parameters_of_a_scenario_round_trip(name, tmp_path):
    scenario = Scenario.load(name).with_changes(
        input_disturbances=({"kind": "constant", "value": [0.1, 0.0, 0.0, 0.0]},),
        trajectory={"type": "circle", "radius": 2.0, "omega": 0.2})
    for node, model in node_models(scenario, tmp_path).items():
        params = parameters(model)
        assert all(not isinstance(v, dict) for v in params.values())
        again = validate(type(model), unflatten(params, type(model)))
        if node == "sim_node":
            assert again.plant == model.plant and again.vehicle == model.vehicle
        else:
            assert again == model, node
    ref = node_models(scenario, tmp_path)["reference_node"]
    assert parameters(ref)["trajectory.radius"] == 2.0
    assert isinstance(ref, ReferenceNodeParams)


@pytest.mark.parametrize(("preset", "mirror"), [("paper", 0.25), ("fast", 0.1)])
def test_a_run_mirrors_clock_and_odom_at_control_instants_at_most_10_hz(preset, mirror,
                                                                         tmp_path):
    scenario = Scenario.load("circle").with_changes(mpc=load_preset(preset)["mpc"])
    sim = node_models(scenario, tmp_path)["sim_node"]
    assert sim.mirror_period == pytest.approx(mirror, abs=1e-12)


@pytest.mark.parametrize("mirror", [0.0, 0.01, 0.02, 0.1, 1.0])
def test_mirror_period_divides_the_control_period_or_is_a_multiple_of_it(mirror):
    SimNodeParams(control_period=0.02, output_period=0.01, mirror_period=mirror)


@pytest.mark.parametrize("mirror", [0.015, 0.03, 0.05])
def test_any_other_mirror_period_is_refused_with_the_rule(mirror):
    with pytest.raises(ValueError, match="multiple of output_period .* or is a multiple of it"):
        SimNodeParams(control_period=0.02, output_period=0.01, mirror_period=mirror)
