"""Linear model: analytic Jacobians vs finite differences, exact ZOH, output matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from quad_mpc.linearization import (LinearModel, discretize, disturbance_matrices,
                                    disturbance_size, hover_model, jacobians, linear_model,
                                    mixer_inverse_matrix, selection_matrix)
from quad_sim.dynamics import continuous_dynamics, hover_input, inverse_mixer
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.state import P, PHI, PSI, Q, R, THETA, VX, VY, VZ

PARAMS = VehicleParams()
HOVER = hover_input(PARAMS)


def finite_difference(x, u, params=PARAMS, h=1e-6):
    """Central differences of the plant's own vector field."""
    a = np.zeros((12, 12))
    b = np.zeros((12, 4))
    for i in range(12):
        e = np.zeros(12)
        e[i] = h
        a[:, i] = (continuous_dynamics(x + e, u, params)
                   - continuous_dynamics(x - e, u, params)) / (2 * h)
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        b[:, i] = (continuous_dynamics(x, u + e, params)
                   - continuous_dynamics(x, u - e, params)) / (2 * h)
    return a, b


# Operating points: hover at several yaws, and generic points with body rates, tilt, drift
# and an unbalanced rotor set (Omega_r != 0), which exercise every gyroscopic term.
POINTS = [
    (np.zeros(12), HOVER),
    (np.array([1, -2, -3, 0, 0, 0, 0, 0, 2.5, 0, 0, 0.0]), HOVER),
    (np.array([0.3, 0.1, -4, 1.0, -0.5, 0.2, 0.2, -0.3, 1.1, 0.7, -0.4, 0.9]),
     np.array([7.0, 0.4, -0.3, 0.05])),
    (np.array([0, 0, 0, -2.0, 1.0, 0.5, -0.6, 0.5, -2.0, -1.5, 2.0, -0.8]),
     np.array([5.0, -0.5, 0.3, -0.05])),
]


@pytest.mark.parametrize("x_op,u_op", POINTS)
def test_jacobians_match_finite_differences(x_op, u_op):
    a, b = jacobians(x_op, u_op, PARAMS)
    a_fd, b_fd = finite_difference(x_op, u_op)
    np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-6)
    np.testing.assert_allclose(b, b_fd, rtol=0, atol=1e-6)


def test_gyroscopic_input_terms_are_present_off_hover():
    # With q != 0 the roll row depends on every input through dOmega_r/du (not only on u2).
    x = POINTS[2][0]
    u = POINTS[2][1]
    _, b = jacobians(x, u, PARAMS)
    w = np.sqrt(inverse_mixer(u, PARAMS))
    domega_r = (np.array([-1, 1, -1, 1]) / (2 * w)) @ mixer_inverse_matrix(PARAMS)
    ix, iy, _ = PARAMS.inertia
    expected_p = -PARAMS.rotor_inertia * x[Q] * domega_r / ix
    expected_p[1] += PARAMS.arm_length / ix
    np.testing.assert_allclose(b[P], expected_p, rtol=1e-12)
    assert abs(b[P, 0]) > 1e-3 and abs(b[Q, 3]) > 1e-3
    # ... and at hover they vanish (p = q = 0, Omega_r = 0).
    _, b_hover = jacobians(np.zeros(12), HOVER, PARAMS)
    assert b_hover[P, 0] == 0.0 and b_hover[Q, 3] == 0.0


def test_hover_jacobian_structure_and_paper_poles():
    a, b = jacobians(np.zeros(12), HOVER, PARAMS)
    g, m = PARAMS.gravity, PARAMS.mass
    assert a[VX, THETA] == pytest.approx(-g) and a[VY, PHI] == pytest.approx(g)
    assert b[VZ, 0] == pytest.approx(-1.0 / m)
    assert b[R, 3] == pytest.approx(1.0 / PARAMS.inertia[2])
    # The paper's quoted poles: -kt/m = -0.1538 (three times) plus integrators.
    eig = np.sort_complex(np.linalg.eigvals(a))
    assert np.sum(np.isclose(eig, -0.1538, atol=1e-4)) == 3
    assert np.sum(np.isclose(eig, 0.0, atol=1e-12)) == 6
    # At yaw psi the horizontal coupling rotates with the yaw.
    psi = 0.7
    x = np.zeros(12)
    x[PSI] = psi
    a_psi, _ = jacobians(x, HOVER, PARAMS)
    assert a_psi[VX, THETA] == pytest.approx(-g * math.cos(psi))
    assert a_psi[VY, THETA] == pytest.approx(-g * math.sin(psi))


def test_jacobians_reject_bad_points():
    with pytest.raises(ConfigError, match="shape"):
        jacobians(np.zeros(11), HOVER, PARAMS)
    with pytest.raises(ConfigError, match="finite"):
        jacobians(np.full(12, np.nan), HOVER, PARAMS)
    with pytest.raises(ConfigError, match="rotor"):
        jacobians(np.zeros(12), np.zeros(4), PARAMS)           # rotors at zero speed
    with pytest.raises(ConfigError, match="rotor"):
        jacobians(np.zeros(12), [95.0, 0, 0, 0], PARAMS)        # beyond omega_max
    x = np.zeros(12)
    x[THETA] = math.pi / 2
    with pytest.raises(ModelValidityError):
        jacobians(x, HOVER, PARAMS)


def test_discretize_scalar_closed_form():
    ad, bd = discretize(np.array([[-2.0]]), np.array([[3.0]]), 0.25)
    assert ad[0, 0] == pytest.approx(math.exp(-0.5), rel=1e-14)
    assert bd[0, 0] == pytest.approx(1.5 * (1 - math.exp(-0.5)), rel=1e-13)


@pytest.mark.parametrize("ts", [0.02, 0.25])
def test_discretize_matches_expm_and_zoh_integral(ts):
    x_op, u_op = POINTS[2]
    a, b = jacobians(x_op, u_op, PARAMS)
    ad, bd = discretize(a, b, ts)
    np.testing.assert_allclose(ad, scipy.linalg.expm(a * ts), rtol=1e-12, atol=1e-12)
    integral, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(a * s) @ b, 0.0, ts,
                                           epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(bd, integral, rtol=1e-9, atol=1e-11)


def test_discretize_rejects_bad_arguments():
    with pytest.raises(ConfigError):
        discretize(np.eye(2), np.ones((3, 1)), 0.1)
    with pytest.raises(ConfigError):
        discretize(np.eye(2), np.ones((2, 1)), 0.0)
    with pytest.raises(ConfigError):
        discretize(np.full((2, 2), np.inf), np.ones((2, 1)), 0.1)


def test_discrete_model_predicts_the_nonlinear_plant_to_second_order():
    model = hover_model(PARAMS, 0.02)
    plant = Plant(PARAMS, dt_internal=1e-3)
    rng = np.random.default_rng(3)
    for scale in (1e-2, 1e-3):
        dx = rng.normal(size=12) * scale
        du = rng.normal(size=4) * scale
        x_next = plant.step(model.x_op + dx, model.u_op + du, 0.02)
        pred = model.x_op + model.Ad @ dx + model.Bd @ du
        err = np.abs(x_next - pred).max()
        # Linearization error is O(scale^2) (plus RK4 error ~1e-12).
        assert err < 20 * scale ** 2


def test_hover_model_fields():
    model = hover_model(PARAMS, 0.25, yaw=0.3, position=(1.0, 2.0, -3.0))
    assert model.Ts == 0.25
    np.testing.assert_array_equal(model.x_op[:3], [1.0, 2.0, -3.0])
    assert model.x_op[PSI] == 0.3
    np.testing.assert_array_equal(model.u_op, HOVER)
    assert model.tracked == (0, 1, 2, 8) and model.measured == (0, 1, 2, 6, 7, 8)
    x = np.arange(12.0)
    np.testing.assert_array_equal(model.C_track @ x, x[[0, 1, 2, 8]])
    np.testing.assert_array_equal(model.C_meas @ x, x[[0, 1, 2, 6, 7, 8]])
    ad, bd = discretize(model.A, model.B, 0.25)
    np.testing.assert_array_equal(model.Ad, ad)
    np.testing.assert_array_equal(model.Bd, bd)
    # Frozen, and its arrays are read-only.
    with pytest.raises(AttributeError):
        model.Ts = 1.0
    with pytest.raises(ValueError):
        model.Ad[0, 0] = 2.0
    assert np.abs(continuous_dynamics(model.x_op, model.u_op, PARAMS)).max() < 1e-12


def test_linear_model_validation():
    model = hover_model(PARAMS, 0.1)
    with pytest.raises(ConfigError, match="selection matrix"):
        LinearModel(model.A, model.B, model.Ad, model.Bd, 0.1, model.x_op, model.u_op,
                    selection_matrix((0, 1)), model.C_meas, (0, 1, 2, 8), model.measured)
    with pytest.raises(ConfigError):
        hover_model(PARAMS, 0.1, tracked=(0, 0, 1))
    with pytest.raises(ConfigError):
        hover_model(PARAMS, 0.1, measured=(12,))
    with pytest.raises(ConfigError):
        hover_model(PARAMS, -0.1)
    with pytest.raises(ConfigError):
        hover_model(PARAMS, 0.1, position=(0, 0))
    custom = linear_model(POINTS[2][0], POINTS[2][1], PARAMS, 0.05, tracked=(0, 1), measured=(2,))
    assert custom.C_track.shape == (2, 12) and custom.C_meas.shape == (1, 12)


def test_disturbance_matrices():
    model = hover_model(PARAMS, 0.02)
    for kind, nd in (("none", 0), ("input", 4), ("acceleration", 6), ("output", 6)):
        ed, cd = disturbance_matrices(model, kind)
        assert ed.shape == (12, nd) and cd.shape == (6, nd)
        assert disturbance_size(model, kind) == nd
    ed, _ = disturbance_matrices(model, "input")
    np.testing.assert_array_equal(ed, model.Bd)
    # Acceleration disturbance = ZOH of unit accelerations on the velocity and rate rows.
    ed, _ = disturbance_matrices(model, "acceleration")
    e = np.zeros((12, 6))
    e[[VX, VY, VZ, P, Q, R], range(6)] = 1.0
    integral, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(model.A * s) @ e, 0.0,
                                           0.02, epsabs=1e-14, epsrel=1e-12)
    np.testing.assert_allclose(ed, integral, rtol=1e-9, atol=1e-12)
    assert ed[0, 0] == pytest.approx(0.5 * 0.02 ** 2, rel=1e-2)     # x += a T^2 / 2
    with pytest.raises(ConfigError, match="allowed"):
        disturbance_matrices(model, "wind")
    with pytest.raises(ConfigError, match="allowed"):
        disturbance_size(model, "wind")
