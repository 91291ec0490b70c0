"""mpc_node's parameters for a controller plugin, its --help, the controller it builds, and
the scenario's controller section."""

import pytest

from quad_mpc.config.nodes import MpcNodeParams
from quad_mpc.config.params import flatten
from quad_mpc.controllers import GuardedController, SafeController
from quad_mpc.controllers.params import build_controller, node_spec
from quad_mpc.ros.entry import help_text
from quad_mpc.scenario import Scenario
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams


def test_plugin_settings_are_parameters_under_its_name():
    spec = node_spec("pid")
    params = {p.name: p for p in flatten(spec.schema, writable=spec.writable)}
    tilt = params["pid.max_tilt"]
    assert "[rad]" in tilt.description and tilt.high == 1.4 and not tilt.read_only
    assert params["controller"].read_only
    assert "mpc.N" in params                      # the control period stays mpc.Ts
    assert node_spec("mpc").schema is MpcNodeParams
    assert node_spec("nonexistent").schema is MpcNodeParams


def test_help_lists_every_installed_controller():
    text = help_text("mpc_node")
    for name in ("controller", "pid.rate_p", "lqr.input_weight", "mpc.N"):
        assert f"  {name}" in text


def _params(**values):
    return node_spec(values.get("controller", "mpc")).schema(**values)


def test_node_builds_the_named_controller_guarded():
    c = build_controller(_params(controller="lqr", lqr={"max_tilt": 0.3}), VehicleParams(),
                         (0, 1, 2, 6, 7, 8), realtime=True)
    assert isinstance(c, GuardedController) and c.budget == 0.02
    assert c.controller.settings.max_tilt == 0.3


def test_unknown_controller_flies_the_safe_command():
    c = build_controller(_params(controller="nope"), VehicleParams(), (0, 1, 2, 6, 7, 8),
                         realtime=False)
    assert isinstance(c.controller, SafeController)
    assert "installed" in c.controller.reason and "pid" in c.controller.reason
    out = c.update(0.0, [0.0] * 6, None)
    assert out.result.fallback and c.faults == 1 and c.budget is None


def _scenario(**controller):
    m = Scenario.load("step").to_mapping()
    m["controller"] = {"preset": "fast", **controller}
    return Scenario.from_mapping(m)


def test_scenario_selects_and_validates_the_controller():
    s = _scenario(name="pid", settings={"max_tilt": 0.3})
    assert s.controller == "pid" and s.build_controller().settings.max_tilt == 0.3
    assert Scenario.from_mapping(s.to_mapping()).controller_settings == {"max_tilt": 0.3}
    with pytest.raises(ConfigError, match="unknown controller 'pidd'.*lqr, mpc, pid"):
        _scenario(name="pidd")
    with pytest.raises(ConfigError, match="max_tilt"):
        _scenario(name="pid", settings={"max_tilt": 5.0})
    with pytest.raises(ConfigError, match="controller.mpc"):
        _scenario(name="mpc", settings={"N": 3})


def test_default_scenario_mapping_is_unchanged():
    """The default controller adds no keys to a scenario's mapping (recorded run configs)."""
    assert set(_scenario().to_mapping()["controller"]) == {"preset", "mpc", "estimator"}
