"""What ``fly`` flies: a scenario from a name, a mapping or a Scenario, with the controller and
changes applied (quad_mpc.testing.as_scenario; ROS-free)."""

from __future__ import annotations

import pytest

from quad_mpc.scenario import Scenario
from quad_mpc.testing import as_scenario
from quad_sim.errors import ConfigError


def test_a_name_a_preset_and_changes():
    s = as_scenario("circle", "paper", duration=2.0)
    base = Scenario.load("circle")
    assert (s.name, s.preset, s.duration) == ("circle", "paper", 2.0)
    assert s.trajectory == base.trajectory
    assert s.mpc == Scenario.from_mapping({"name": "x", "controller": {"preset": "paper"}}).mpc


def test_a_mapping_and_a_controller_section():
    s = as_scenario({"name": "mine", "duration": 1.0, "trajectory": {"type": "hover"}},
                    {"preset": "fast", "mpc": {"N": 12, "M": 12}})
    assert (s.name, s.preset, s.mpc["N"], s.duration) == ("mine", "fast", 12, 1.0)


def test_a_scenario_is_flown_as_given():
    s = Scenario.load("step")
    assert as_scenario(s) is s
    assert as_scenario(s, duration=1.0).duration == 1.0


def test_bad_input_is_one_clear_error():
    with pytest.raises(ConfigError, match="unknown controller preset"):
        as_scenario("circle", "sideways")
    with pytest.raises(ConfigError, match="is a fleet"):
        as_scenario({"name": "f", "fleet": {"uav1": {}}})
    with pytest.raises(ConfigError, match="duration"):
        as_scenario("circle", duration=-1.0)
