"""The CasADi copy of the plant's vector field: equal to quad_sim's where the controllers fly,
its Jacobians equal to quad_mpc.linearization's, the gyroscopic knee smooth."""

import numpy as np
import pytest

from quad_mpc.linearization import jacobians, mixer_inverse_matrix
from quad_mpc.mpc.symbolic import OMEGA_KNEE, Linearization, vector_field
from quad_sim.dynamics import continuous_dynamics, mixer
from quad_sim.params import VehicleParams

P = VehicleParams()
RNG = np.random.default_rng(7)


def _points(n, lo=0.2, hi=0.8):
    x = RNG.normal(size=(n, 12)) * 0.5
    rotors = RNG.uniform(lo, hi, size=(n, 4)) * P.omega_max ** 2
    return x, np.array([mixer(r, P) for r in rotors])


def test_vector_field_is_the_plants_above_the_knee():
    f = vector_field(P)
    for x, u in zip(*_points(50)):
        np.testing.assert_allclose(np.asarray(f(x, u, np.zeros(4), np.zeros(6))).ravel(),
                                   continuous_dynamics(x, u, P), rtol=1e-12, atol=1e-12)


def test_buffered_linearization_equals_the_analytic_jacobians():
    xs, us = _points(30)
    f, a, b = Linearization(P, 30)(xs, us, np.zeros(4), np.zeros(6))
    assert f.shape == (30, 12) and a.shape == (30, 12, 12) and b.shape == (30, 12, 4)
    for i in range(30):
        ja, jb = jacobians(xs[i], us[i], P)
        np.testing.assert_allclose(a[i], ja, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(b[i], jb, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f[i], continuous_dynamics(xs[i], us[i], P), atol=1e-12)


def test_disturbances_enter_as_documented():
    x, u = _points(1)
    lin = Linearization(P, 1)
    d_in = np.array([0.3, 0.01, -0.02, 0.001])
    f_in = lin(x, u, d_in, np.zeros(6))[0][0]
    np.testing.assert_allclose(f_in, continuous_dynamics(x[0], u[0] + d_in, P), atol=1e-12)
    d_acc = np.array([0.1, -0.2, 0.3, 1.0, -1.0, 0.5])
    f_acc = lin(x, u, np.zeros(4), d_acc)[0][0]
    expect = continuous_dynamics(x[0], u[0], P)
    expect[[3, 4, 5, 9, 10, 11]] += d_acc
    np.testing.assert_allclose(f_acc, expect, atol=1e-12)


@pytest.mark.parametrize("frac", [0.0, 0.5 * OMEGA_KNEE, 0.999 * OMEGA_KNEE])
def test_below_the_knee_the_gyroscopic_term_is_bounded_and_smooth(frac):
    # A rotor (nearly) at rest: the moment differs from the plant's by at most Ir |q| W_knee/2
    # and the Jacobian stays finite (IPOPT's Hessian regularization needs it).
    x = np.zeros(12)
    x[9:12] = [3.0, -4.0, 1.0]
    rotors = np.full(4, 0.3 * P.omega_max ** 2)
    rotors[1] = (frac * P.omega_max) ** 2
    u = mixer(rotors, P)
    f, a, b = Linearization(P, 1)(x[None], u[None], np.zeros(4), np.zeros(6))
    true = continuous_dynamics(x, u, P)
    knee = OMEGA_KNEE * P.omega_max
    bound = P.rotor_inertia * 4.0 * knee / 2.0 / min(P.inertia[:2])
    assert np.abs(f[0] - true).max() <= bound + 1e-12
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    assert np.abs(b).max() < 1e3
    assert np.allclose(mixer_inverse_matrix(P) @ u, rotors)
