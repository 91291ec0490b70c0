"""The configuration schema: one-line errors, defaults of the runtime objects, scenarios."""

from __future__ import annotations

import dataclasses

import pytest

from quad_sim.config.base import validate
from quad_mpc.config.mpc import MpcSchema
from quad_sim.config.vehicle import VehicleSchema
from quad_mpc.estimator import EstimatorConfig
from quad_mpc.mpc import MpcConfig
from quad_mpc.scenario import Scenario
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.sensor import SensorConfig


@pytest.mark.parametrize("data,match", [
    ({"N": 0}, r"^mpc\.N: must be greater than or equal to 1, got 0$"),
    ({"N": True}, r"^mpc\.N: must be a valid integer, got True$"),
    ({"Ts": "0.1"}, r"^mpc\.Ts: must be a valid number, got '0\.1'$"),
    ({"horizon": 3}, r"^mpc\.horizon: unknown key 'horizon' \(allowed: Ts, N, M, "),
    ({"soft_penaly": 3.0}, r"did you mean soft_penalty\?"),
    ({"N": 0, "M": 0}, r"\(and 1 more problem\)$"),
])
def test_errors_are_one_line_naming_path_value_and_what_is_allowed(data, match):
    with pytest.raises(ConfigError, match=match) as info:
        validate(MpcSchema, data, "mpc")
    assert "\n" not in str(info.value)


def test_runtime_objects_take_their_defaults_and_validation_from_the_schema():
    assert dataclasses.asdict(VehicleParams()) == {
        k: v for k, v in VehicleSchema().model_dump().items()}
    assert MpcConfig() == MpcConfig.from_mapping(MpcSchema().model_dump())
    assert EstimatorConfig().disturbance_model == "input_lateral"
    assert SensorConfig(noise_std=0.5).noise_std == (0.5,) * 6
    with pytest.raises(ConfigError, match=r"^vehicle\.mass: must be greater than 0"):
        VehicleParams(mass=0.0)
    with pytest.raises(ConfigError, match=r"^sensor\.indices\[0\]: must be less than"):
        SensorConfig(indices=(12,))


def test_scenario_errors_name_the_key_path():
    base = {"name": "x"}
    cases = [({"plant": {"mismatch": {"mas": 1.0}}}, r"^plant\.mismatch\.mas: unknown key"),
             ({"controller": {"mpc": {"N": -1}}}, r"^controller\.mpc\.N: must be greater"),
             ({"sensor": {"indices": [0, 0]}}, r"^sensor: indices must be distinct"),
             ({"plant": {"input_disturbances": [{"kind": "gale"}]}},
              r"^plant\.input_disturbances: .*kind must be one of"),
             ({"timing": {"output_dt": 0.03}}, r"output_dt \(0\.03\) must divide")]
    for extra, match in cases:
        with pytest.raises(ConfigError, match=match):
            Scenario.from_mapping({**base, **extra})


def test_scenario_builds_its_controller_configuration_once():
    scenario = Scenario.load("circle")
    assert scenario.mpc_config() is scenario.mpc_config()
    assert scenario.estimator_config() is scenario.estimator_config()
    changed = scenario.with_mpc(N=10)
    assert changed.mpc_config().N == 10 and scenario.mpc_config().N == 30
    assert Scenario.from_mapping(scenario.to_mapping()) == scenario
