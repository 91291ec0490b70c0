"""Controllers by entry point: names, errors, settings validation."""

import pytest

from quad_mpc.controllers import (Controller, ControllerLoadError, UnknownControllerError,
                                  installed, load, make)
from quad_mpc.controllers.registry import GROUP
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

VEHICLE = VehicleParams()


def test_shipped_controllers_are_registered():
    names = installed()
    assert {"mpc", "pid", "lqr"} <= set(names)
    assert all(ep.group == GROUP for ep in names.values())
    assert all(issubclass(load(n), Controller) for n in ("mpc", "pid", "lqr"))


def test_unknown_name_is_one_line_listing_the_installed():
    with pytest.raises(UnknownControllerError) as info:
        load("pidd")
    msg = str(info.value)
    assert "\n" not in msg and "'pidd'" in msg
    for name in ("lqr", "mpc", "pid"):
        assert name in msg
    assert isinstance(info.value, ConfigError)


def test_settings_are_validated_with_the_plugin_schema():
    with pytest.raises(ConfigError, match="position_p"):
        make("pid", VEHICLE, 0.02, {"position_p": [1.0, 2.0]})
    with pytest.raises(ConfigError, match="unknown key 'kp'"):
        make("pid", VEHICLE, 0.02, {"kp": 1.0})
    with pytest.raises(ConfigError, match="mpc.Ts"):
        make("mpc", VEHICLE, 0.02, {"Ts": 0.05, "time_limit": 0.01})


def test_a_controller_that_fails_to_build_is_a_load_error(monkeypatch):
    from quad_mpc.controllers import lqr

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(lqr.HoverLqr, "__init__", broken)
    with pytest.raises(ControllerLoadError, match="'lqr' failed to build: RuntimeError: boom"):
        make("lqr", VEHICLE, 0.02)


def test_registry_docstring_example():
    assert make("pid", VEHICLE, 0.02).update(0.0, [0.0] * 6, None).result.u.round(4).tolist() \
        == [round(VEHICLE.hover_thrust, 4), 0.0, 0.0, 0.0]
