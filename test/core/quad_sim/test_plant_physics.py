"""Physics of the nonlinear plant: equilibria, closed forms, signs, invariants, cross-checks."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from quad_sim import dynamics
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant, mix, saturated_omega_sq, wrap_angle
from quad_sim.state import P, PHI, PSI, Q, R, THETA, VX, VY, VZ, X, Y, Z


def _load_rotmat_model():
    # Loaded by path: works whether or not test/ becomes a package ("test" is also a stdlib
    # package name, so a plain "from test.core import ..." is not safe).
    path = Path(__file__).with_name("rotmat_model.py")
    spec = importlib.util.spec_from_file_location("rotmat_model", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


rotmat_model = _load_rotmat_model()
PARAMS = VehicleParams()


def _run(plant: Plant, x0, u, duration: float, dt: float = 0.25) -> np.ndarray:
    x = np.asarray(x0, dtype=float)
    for _ in range(round(duration / dt)):
        x = plant.step(x, u, dt)
    return x


def _angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([wrap_angle(d) for d in np.ravel(a - b)]).reshape(np.shape(a))


# ------------------------------------------------------------------ plain floats == numpy
def test_float_saturation_matches_dynamics_saturate_motors():
    rng = np.random.default_rng(1)
    lo, hi = PARAMS.input_bounds()
    w_max = PARAMS.omega_max ** 2
    for _ in range(300):
        u = rng.uniform(1.3 * lo - [5, 0, 0, 0], 1.3 * hi)
        w = saturated_omega_sq(*u, PARAMS.kf, PARAMS.km, w_max)
        u_ref, omega_ref = dynamics.saturate_motors(u, PARAMS)
        np.testing.assert_allclose(mix(*w, PARAMS.kf, PARAMS.km), u_ref, rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_allclose(np.sqrt(w), omega_ref, rtol=1e-12, atol=1e-9)


# ------------------------------------------------------------------ equilibria, closed forms
def test_hover_stays_put_for_10_s():
    x0 = np.zeros(12)
    x0[[X, Y, Z, PSI]] = [1.0, -2.0, -4.0, 0.7]
    plant = Plant()
    x = _run(plant, x0, dynamics.hover_input(PARAMS), 10.0, dt=1.0)
    assert plant.t == pytest.approx(10.0)
    np.testing.assert_allclose(x, x0, rtol=0, atol=1e-9)


def test_free_fall_with_linear_drag_matches_closed_form():
    m, g, kt = PARAMS.mass, PARAMS.gravity, PARAMS.kt[2]
    x0 = np.zeros(12)
    x0[[Z, VX]] = [-50.0, 2.0]
    plant = Plant()
    x = x0
    for k in range(1, 31):
        x = plant.step(x, np.zeros(4), 0.1)
        t = 0.1 * k
        decay = math.exp(-kt * t / m)
        v_inf = m * g / kt
        assert x[VZ] == pytest.approx(v_inf * (1.0 - decay), abs=1e-10)
        assert x[Z] == pytest.approx(-50.0 + v_inf * (t - m / kt * (1.0 - decay)), abs=1e-10)
        assert x[VX] == pytest.approx(2.0 * decay, abs=1e-12)
        assert x[X] == pytest.approx(2.0 * m / kt * (1.0 - decay), abs=1e-10)
        assert np.all(x[[Y, VY, PHI, THETA, PSI, P, Q, R]] == 0.0)
    assert plant.last_applied_input.tolist() == [0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("channel, delta", [(1, 0.02), (2, 0.02), (3, 0.005)])
def test_moment_signs_in_frd_ned(channel, delta):
    """+u2 rolls right and moves toward +y; +u3 pitches up and moves toward -x; +u4 yaws +."""
    plant = Plant()
    hover = dynamics.hover_input(PARAMS)
    u = hover.copy()
    u[channel] += delta
    x = _run(plant, np.zeros(12), u, 0.5)
    x = _run(plant, x, hover, 1.0)
    if channel == 1:
        assert x[PHI] > 0.01 and x[VY] > 0.0 and x[Y] > 1e-3
        assert abs(x[X]) < 1e-6 and abs(x[THETA]) < 1e-6
    elif channel == 2:
        assert x[THETA] > 0.01 and x[VX] < 0.0 and x[X] < -1e-3
        assert abs(x[Y]) < 1e-6 and abs(x[PHI]) < 1e-6
    else:
        assert x[R] > 0.0 and x[PSI] > 1e-3
        assert np.abs(x[[X, Y, PHI, THETA]]).max() < 1e-9


def test_energy_and_angular_momentum_conserved_without_drag():
    params = PARAMS.replace(kt=(0.0, 0.0, 0.0), kr=(0.0, 0.0, 0.0), rotor_inertia=0.0,
                            inertia=(7e-3, 9e-3, 1.3e-2))
    inertia = np.array(params.inertia)
    m, g = params.mass, params.gravity

    def invariants(x):
        w = x[[P, Q, R]]
        energy = 0.5 * m * x[[VX, VY, VZ]] @ x[[VX, VY, VZ]] + 0.5 * w @ (inertia * w) \
            - m * g * x[Z]
        body_l = inertia * w
        world_l = dynamics.rotation_matrix(*x[[PHI, THETA, PSI]]) @ body_l
        return energy, np.linalg.norm(body_l), world_l

    x = np.array([0, 0, 0, 1.0, -0.5, 0.2, 0.1, 0.2, 0.3, 0.4, -0.3, 3.0])
    e0, lb0, lw0 = invariants(x)
    plant = Plant(params)
    for _ in range(20):
        x = plant.step(x, np.zeros(4), 0.25)
        e, lb, lw = invariants(x)
        assert e == pytest.approx(e0, rel=1e-9, abs=1e-9)
        assert lb == pytest.approx(lb0, rel=1e-9)
        np.testing.assert_allclose(lw, lw0, rtol=0, atol=1e-9 * np.linalg.norm(lw0))
    # The rotation is not trivial: the attitude moved a lot.
    assert abs(wrap_angle(x[PSI] - 0.3)) > 1.0


# ------------------------------------------------------------------ independent model
@pytest.mark.parametrize("case", range(6))
def test_agrees_with_rotation_matrix_model(case):
    rng = np.random.default_rng(100 + case)
    params = PARAMS.scaled(*rng.uniform(0.8, 1.2, 5))
    if case == 4:
        params = params.replace(motor_time_constant=0.05)
    x0 = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), rng.uniform(-0.4, 0.4, 2),
                         rng.uniform(-3, 3, 1), rng.uniform(-0.5, 0.5, 3)])
    inputs = [[params.hover_thrust * rng.uniform(0.7, 1.3), *rng.uniform(-0.05, 0.05, 2),
               rng.uniform(-0.02, 0.02)] for _ in range(8)]
    if case == 5:
        inputs[2] = [85.0, 3.0, -2.0, 0.5]     # several motors saturated for 0.25 s
    force, torque = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.005, 0.005, 3)
    ref = rotmat_model.RotMatQuad(params).simulate(x0, inputs, 0.25, force, torque)
    plant = Plant(params, external=[{"kind": "constant", "force": force.tolist(),
                                     "torque": torque.tolist()}])
    x = x0
    for u, x_ref in zip(inputs, ref):
        x = plant.step(x, u, 0.25)
        d = x - x_ref
        d[[PHI, PSI]] = _angle_diff(x[[PHI, PSI]], x_ref[[PHI, PSI]])
        assert np.abs(d).max() < 1e-6, (case, d)


def test_constant_input_disturbance_equals_shifted_command():
    bias = [0.1, 0.1, 0.1, 0.1]
    x0 = np.zeros(12)
    u = dynamics.hover_input(PARAMS)
    a = _run(Plant(input_disturbances=[{"kind": "constant", "value": bias}]), x0, u, 2.0)
    b = _run(Plant(), x0, u + bias, 2.0)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert a[PSI] > 0.1   # the 0.1 N m yaw bias is not negligible for the open loop


# ------------------------------------------------------------------ saturation
def test_saturation_is_per_motor_not_per_input():
    lo, hi = PARAMS.input_bounds()
    u = np.array([50.0, 22.0, 0.0, 0.0])
    assert np.all((lo <= u) & (u <= hi))   # inside the per-input box, yet motor 4 saturates
    plant = Plant()
    plant.step(np.zeros(12), u, 1e-3)
    omega = plant.last_rotor_speeds
    applied = plant.last_applied_input
    w_unsat = dynamics.inverse_mixer(u, PARAMS)
    assert w_unsat[3] > PARAMS.omega_max ** 2 and np.all(w_unsat[:3] > 0)
    assert omega[3] == PARAMS.omega_max
    np.testing.assert_allclose(omega[:3], np.sqrt(w_unsat[:3]), rtol=1e-14)
    assert omega[0] == omega[2]                    # motors 1 and 3 unchanged and equal
    assert applied[0] < u[0] and applied[1] < u[1]  # thrust and roll lost to saturation
    assert applied[2] == 0.0
    assert applied[3] > 0.0                          # and a yaw moment appears
    np.testing.assert_allclose(applied, dynamics.saturate_motors(u, PARAMS)[0], rtol=1e-12)


def test_saturation_at_zero_speed():
    u = np.array([0.5, 1.0, 0.0, 0.0])       # needs a negative Omega_2^2
    plant = Plant()
    plant.step(np.zeros(12), u, 1e-3)
    assert plant.last_rotor_speeds[1] == 0.0
    assert np.all(plant.last_rotor_speeds[[0, 2, 3]] > 0.0)
    np.testing.assert_allclose(plant.last_applied_input,
                               dynamics.saturate_motors(u, PARAMS)[0], rtol=1e-12)


def test_unsaturated_input_is_applied():
    u = np.array([7.0, 0.3, -0.2, 0.05])
    plant = Plant()
    plant.step(np.zeros(12), u, 1e-3)
    np.testing.assert_allclose(plant.last_applied_input, u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(plant.last_disturbed_input, u, rtol=0, atol=0)


# ------------------------------------------------------------------ motor lag
def test_motor_lag_first_order_response():
    tau = 0.05
    params = PARAMS.replace(motor_time_constant=tau)
    plant = Plant(params)
    hover = dynamics.hover_input(params)
    x = plant.step(np.zeros(12), hover, 0.01)      # starts in steady state at the hover command
    w0 = plant.motor_state.copy()
    np.testing.assert_allclose(plant.last_applied_input, hover, rtol=1e-12, atol=1e-15)
    u = hover + [1.0, 0, 0, 0]
    w_target = dynamics.inverse_mixer(u, params)
    for k in range(1, 11):
        x = plant.step(x, u, 0.01)
        expected = w_target + (w0 - w_target) * math.exp(-0.01 * k / tau)
        np.testing.assert_allclose(plant.motor_state, expected, rtol=1e-12)
    # The paper's configuration (no lag) applies the command at once.
    plain = Plant()
    plain.step(np.zeros(12), u, 0.01)
    assert plain.motor_state is None
    np.testing.assert_allclose(plain.last_applied_input, u, rtol=1e-12)


def test_motor_lag_initial_rotor_speeds():
    params = PARAMS.replace(motor_time_constant=0.02)
    plant = Plant(params)
    plant.reset(0.0, rotor_speeds=[0.0, 0.0, 0.0, 0.0])
    x = plant.step(np.zeros(12), dynamics.hover_input(params), 0.01)
    assert x[VZ] > 0.0   # spinning up from rest: the vehicle sinks at first
    assert np.all(plant.last_rotor_speeds < math.sqrt(params.hover_thrust / 4 / params.kf))
