"""One reference for the equations of motion: :func:`quad_sim.dynamics.state_derivative`.

Every faster form of the same vector field is checked against it, to rounding, at random
states, applied inputs, rotor speeds, wrenches and vehicles: the plant's plain-float code
(``plant.make_float_derivative``), its compiled twin (``kernel._derivative``, numba) and the
vectorised one (``BatchPlant``). The symbolic (CasADi) form is the controller's, checked
against the same reference in ``test/core/mpc/test_symbolic.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_sim import dynamics
from quad_sim.batch import BatchPlant
from quad_sim.params import VehicleParams
from quad_sim.plant import THETA_LIMIT, float_state_derivative

PARAMS = VehicleParams()


def _cases(n: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = rng.normal(size=12) * [5, 5, 5, 3, 3, 3, 1, 0.5, 3, 4, 4, 4]
        u = rng.normal(size=4) * [10, 5, 5, 0.5] + [6, 0, 0, 0]
        omega_r = rng.normal() * 200
        force, torque = rng.normal(size=3), rng.normal(size=3) * 0.1
        yield x, u, omega_r, force, torque, PARAMS.scaled(*rng.uniform(0.5, 1.5, 5))


def _drive(u, omega_r, force, torque, params) -> tuple[float, ...]:
    """(u1, fx, fy, fz, mx, my, mz, hr): the drive the fast forms take."""
    arm = params.arm_length
    return (u[0], *force, arm * u[1] + torque[0], arm * u[2] + torque[1], u[3] + torque[2],
            params.rotor_inertia * omega_r)


def _plant(x, u, omega_r, force, torque, params):
    return np.array(float_state_derivative(x, u, params, omega_r, force, torque))


def _kernel(x, u, omega_r, force, torque, params):
    kernel = pytest.importorskip("quad_sim.kernel", reason="numba (the 'compiled' extra)")
    acc = kernel._derivative(kernel.coefficients(params, THETA_LIMIT), *x[3:12],
                             *_drive(u, omega_r, force, torque, params))
    return np.array([*x[3:6], *acc])


def _batch(x, u, omega_r, force, torque, params):
    plant = BatchPlant(params, 1e-3, 1)
    column = [np.array([v]) for v in x[3:12]]
    drive = tuple(np.array([v]) for v in _drive(u, omega_r, force, torque, params))
    acc = plant._derivative(*column, drive)
    return np.array([*x[3:6], *(float(a[0]) for a in acc)])


@pytest.mark.parametrize("form", [_plant, _kernel, _batch], ids=["plant", "kernel", "batch"])
def test_every_fast_form_is_the_reference_to_rounding(form):
    for x, u, omega_r, force, torque, params in _cases():
        ref = dynamics.state_derivative(x, u, params, omega_r, force, torque)
        np.testing.assert_allclose(form(x, u, omega_r, force, torque, params), ref,
                                   rtol=1e-12, atol=1e-12)
