"""quad_sim.wind: Dryden turbulence statistics, determinism, validation, and the drag on the
airspeed in the plant against the reference equations (quad_sim.dynamics with ``wind``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from quad_sim.dynamics import residual_rotor_speed, saturate_motors, state_derivative
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.wind import FT, W20_KNOTS, low_altitude_parameters, make_wind

TURBULENT = {"mean": [3.0, 1.0, 0.0], "turbulence": {"intensity": "moderate", "seed": 4}}


def test_low_altitude_rules_at_1000_ft_give_equal_scales_and_intensities():
    p = low_altitude_parameters(1000 * FT, "light")
    assert p["L_u"] == pytest.approx(1000 * FT) and p["L_w"] == pytest.approx(1000 * FT)
    assert p["sigma_u"] == pytest.approx(p["sigma_w"])
    assert p["sigma_w"] == pytest.approx(0.1 * 15 * 0.514444)


@pytest.mark.parametrize("intensity", sorted(W20_KNOTS))
def test_sampled_filters_have_the_models_variance_from_the_start(intensity):
    wind = make_wind({"mean": [2.0, 0.0, 0.0], "turbulence": {"intensity": intensity}})
    gusts = wind.evaluator(0)
    p = wind.turbulence.parameters()
    q = gusts._lq @ gusts._lq.T
    stationary = scipy.linalg.solve_discrete_lyapunov(gusts._ad, q)
    std = np.sqrt(np.diag(gusts._c @ stationary @ gusts._c.T))
    np.testing.assert_allclose(std, [p["sigma_u"], p["sigma_v"], p["sigma_w"]], rtol=1e-9)


def test_sample_statistics_match_the_model():
    wind = make_wind({"mean": [5.0, 0.0, 0.0], "turbulence": {"intensity": "light",
                                                              "altitude": 3.048}})
    ev = wind.evaluator(0)
    g = np.array([ev(t) for t in np.arange(0.0, 600.0, 0.05)]) - (5.0, 0.0, 0.0)
    p = wind.turbulence.parameters()
    # 600 s is ~ 300 correlation times of u at 5 m/s (L_u = 9.1 m at 10 ft): +-15 %.
    np.testing.assert_allclose(g.std(axis=0), [p["sigma_u"], p["sigma_v"], p["sigma_w"]],
                               rtol=0.15)


def test_wind_depends_on_time_and_seeds_only():
    wind = make_wind(TURBULENT)
    times = np.arange(0.0, 25.0, 0.003)
    a, b = wind.evaluator(7), wind.evaluator(7)
    forward = [a(t) for t in times]
    late_first = [b(t) for t in times[::-1]]
    assert forward == late_first[::-1]
    assert forward != [wind.evaluator(8)(t) for t in times]
    assert make_wind({"mean": [1.0, 0, 0]}).at(3.0).tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("spec,match", [
    ({"mean": [0, 0, 0], "turbulence": {"intensity": "light"}}, r"needs an airspeed"),
    ({"mean": [1, 0, 0], "turbulence": {"intensity": "gale"}}, r"intensity must be one of"),
    ({"mean": [1, 0, 0], "turbulence": {"altitude": 1.0}}, r"altitude must lie in"),
    ({"mean": [1, 0, 0], "turbulence": {"altitude": 400.0}}, r"altitude must lie in"),
    ({"mean": [1, 0, 0], "turbulence": {"period": 0.0}}, r"period must be >"),
    ({"mean": [80, 0, 0]}, r"wind.mean components must lie in"),
    ({"mean": [1, 0]}, r"wind.mean must have 3 elements"),
    ({"speed": 3}, r"unknown key\(s\) \['speed'\] in wind"),
    ({"mean": [1, 0, 0], "turbulence": {"sigma": 1}}, r"unknown key.*wind.turbulence"),
])
def test_bad_settings_are_one_line_errors(spec, match):
    with pytest.raises(ConfigError, match=match) as info:
        make_wind(spec)
    assert "\n" not in str(info.value)


def reference_run(params, x, u, wind_at, h, n):
    """RK4 of the reference equations (drag on v - w), the plant's stage times."""
    applied, omega = saturate_motors(u, params)
    wr = residual_rotor_speed(omega)
    t = 0.0
    for _ in range(n):
        def f(xx, tt):
            return state_derivative(xx, applied, params, wr, wind=wind_at(tt))
        k1 = f(x, t)
        k2 = f(x + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(x + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(x + h * k3, t + h)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return x


@pytest.mark.parametrize("compiled", [False, True])
def test_plant_drag_on_airspeed_matches_the_reference_steady(compiled):
    params = VehicleParams(kt=(0.3, 0.25, 0.4))
    spec = {"mean": [4.0, -2.0, 0.5]}
    u = np.array([params.hover_thrust * 1.01, 0.001, -0.002, 0.0005])
    x0 = np.zeros(12)
    x0[3:6] = (1.0, 0.5, -0.2)
    plant = Plant(params, dt_internal=1e-3, wind=spec, compiled=compiled)
    got = plant.step(x0, u, 0.5)
    want = reference_run(params, x0, u, lambda t: spec["mean"], 1e-3, 500)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    still = Plant(params, dt_internal=1e-3).step(x0, u, 0.5)
    assert np.abs(got - still).max() > 1e-3           # the wind does something


def test_plant_drag_on_airspeed_matches_the_reference_turbulent():
    params = VehicleParams(kt=(0.3, 0.25, 0.4))
    u = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    plant = Plant(params, dt_internal=1e-3, wind=TURBULENT, seed=3)
    got = plant.step(np.zeros(12), u, 0.4)
    air = make_wind(TURBULENT).evaluator(3)
    want = reference_run(params, np.zeros(12), u, air, 1e-3, 400)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_the_vehicle_drifts_downwind():
    params = VehicleParams(kt=(0.3, 0.3, 0.3))
    plant = Plant(params, wind={"mean": [0.0, 3.0, 0.0]})
    x = plant.step(np.zeros(12), np.array([params.hover_thrust, 0, 0, 0]), 1.0)
    assert x[4] > 0.5 and abs(x[3]) < 1e-9

