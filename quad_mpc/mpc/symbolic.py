"""The plant's vector field as a CasADi expression: Jacobians for the LTV MPC, RK4 for the NMPC.

:func:`quad_sim.dynamics.state_derivative` is written with ``math`` on floats (the plant must
stay fast in NumPy), so it cannot be traced by CasADi; this module writes the same equations
once more on CasADi symbols. ``test/core/mpc/test_symbolic.py`` checks that both agree (and
that the Jacobians equal :func:`quad_mpc.linearization.jacobians`) at random states.

Inside the motor limits (where the controllers operate) the saturation of
:func:`quad_sim.dynamics.continuous_dynamics` is inactive; the residual rotor speed then is
``-W1 + W2 - W3 + W4`` with ``W_i = sqrt(Omega_i^2(u))``. Below the knee
``Omega_i^2 < (OMEGA_KNEE omega_max)^2`` the square root is continued by its tangent at the
knee: the square root's curvature grows without bound towards a rotor at rest, and IPOPT's
Hessian then needed regularization 1e3-1e4 and did not converge in 500 iterations on the first
step of the 3 rad/s circle (17 iterations with the tangent). Where the tangent is used the
gyroscopic moment differs from the plant's by at most ``Ir |p, q| W_knee / 2`` per rotor (two
rotors at rest, 5 rad/s: 0.025 N m for this vehicle); above it the model is the plant's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_mpc.linearization import mixer_inverse_matrix
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX

#: Rotor speed, as a fraction of omega_max, below which the gyroscopic term's square root is
#: continued by its tangent (smooth, bounded curvature; see the module docstring).
OMEGA_KNEE = 0.1
#: Size of the acceleration disturbance (dvx, dvy, dvz [m/s^2], dp, dq, dr [rad/s^2]).
ND_ACC = 6


def casadi_module() -> Any:
    """``import casadi`` with a ConfigError that says how to install it."""
    try:
        import casadi
    except ImportError:
        raise ConfigError("mpc.model 'ltv' and 'nmpc' need CasADi, the 'ltv-nmpc' extra "
                          "(pip install -c constraints.txt casadi); allowed without it: "
                          "'hover'") from None
    return casadi


def vector_field(params: VehicleParams) -> Any:
    """CasADi Function ``f(x (12), u (4), d_in (4), d_acc (6)) -> dx/dt (12)``.

    ``u + d_in`` is the input the motors see (the ``"input"`` disturbance model) and ``d_acc``
    adds to the translational and rotational accelerations (the ``"acceleration"`` model).
    """
    ca = casadi_module()
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    d_in, d_acc = ca.SX.sym("d_in", NU), ca.SX.sym("d_acc", ND_ACC)
    ua = u + d_in
    m, g, arm = params.mass, params.gravity, params.arm_length
    ix, iy, iz = params.inertia
    ktx, kty, ktz = params.kt
    krx, kry, krz = params.kr
    ir = params.rotor_inertia
    w_sq = ca.mtimes(ca.DM(mixer_inverse_matrix(params)), ua)
    knee_sq = (OMEGA_KNEE * params.omega_max) ** 2
    knee = OMEGA_KNEE * params.omega_max
    w = ca.if_else(w_sq >= knee_sq, ca.sqrt(ca.fmax(w_sq, knee_sq)),
                   0.5 * knee + w_sq / (2.0 * knee))
    omega_r = -w[0] + w[1] - w[2] + w[3]
    vx, vy, vz = x[3], x[4], x[5]
    phi, theta, psi, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    sphi, cphi = ca.sin(phi), ca.cos(phi)
    sth, cth = ca.sin(theta), ca.cos(theta)
    spsi, cpsi = ca.sin(psi), ca.cos(psi)
    u1 = ua[0]
    ax = (-u1 * (cphi * sth * cpsi + sphi * spsi) - ktx * vx) / m + d_acc[0]
    ay = (-u1 * (cphi * sth * spsi - sphi * cpsi) - kty * vy) / m + d_acc[1]
    az = (-u1 * cphi * cth - ktz * vz) / m + g + d_acc[2]
    pdot = (arm * ua[1] + (iy - iz) * q * r - ir * q * omega_r - krx * p) / ix + d_acc[3]
    qdot = (arm * ua[2] + (iz - ix) * p * r + ir * p * omega_r - kry * q) / iy + d_acc[4]
    rdot = (ua[3] + (ix - iy) * p * q - krz * r) / iz + d_acc[5]
    t = q * sphi + r * cphi
    xdot = ca.vertcat(vx, vy, vz, ax, ay, az, p + t * sth / cth, q * cphi - r * sphi,
                      t / cth, pdot, qdot, rdot)
    return ca.Function("f", [x, u, d_in, d_acc], [xdot], ["x", "u", "d_in", "d_acc"],
                       ["xdot"])


class Linearization:
    """The vector field and its Jacobians at ``horizon`` points, evaluated in place.

    A CasADi Function mapped over the points, called through CasADi's zero-copy buffer
    interface into preallocated NumPy arrays. Why not a plain call: converting its DM results
    to NumPy cost 200 us for 30 points on the development machine, the evaluation itself 40 us.

    Parameters
    ----------
    params : VehicleParams
    horizon : int
        Number of points per call.
    """

    def __init__(self, params: VehicleParams, horizon: int) -> None:
        ca = casadi_module()
        f = vector_field(params)
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        d_in, d_acc = ca.SX.sym("d_in", NU), ca.SX.sym("d_acc", ND_ACC)
        xdot = f(x, u, d_in, d_acc)
        one = ca.Function("lin", [x, u, d_in, d_acc],
                          [xdot, ca.densify(ca.jacobian(xdot, x)),
                           ca.densify(ca.jacobian(xdot, u))])
        self.function = one.map(horizon, [False, False, True, True], [False, False, False], {})
        self.horizon = horizon
        # CasADi is column-major: a C-ordered (n, 12) array is its (12, n) matrix, and the
        # (12, 12 n) Jacobian block row comes back as the C-ordered (n, 12, 12) stack of
        # transposed Jacobians.
        self._x, self._u = np.zeros((horizon, NX)), np.zeros((horizon, NU))
        self._d_in, self._d_acc = np.zeros(NU), np.zeros(ND_ACC)
        self._f = np.zeros((horizon, NX))
        self._at, self._bt = np.zeros((horizon, NX, NX)), np.zeros((horizon, NU, NX))
        self._buffer, self._eval = self.function.buffer()
        for i, a in enumerate((self._x, self._u, self._d_in, self._d_acc)):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate((self._f, self._at, self._bt)):
            self._buffer.set_res(i, memoryview(a))

    def __call__(self, x: np.ndarray, u: np.ndarray, d_in: np.ndarray, d_acc: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the points ``x`` (n, 12), ``u`` (n, 4) with the disturbances ``d_in`` (4,) and
        ``d_acc`` (6,): ``(f (n, 12), A (n, 12, 12), B (n, 12, 4))``, fresh arrays."""
        self._x[:] = x
        self._u[:] = u
        self._d_in[:] = d_in
        self._d_acc[:] = d_acc
        self._eval()
        return (self._f.copy(), self._at.transpose(0, 2, 1).copy(),
                self._bt.transpose(0, 2, 1).copy())


def rk4_step(f: Any, x: Any, u: Any, d_in: Any, d_acc: Any, ts: float) -> Any:
    """One classical Runge-Kutta step of ``f`` over ``ts`` with the input held (symbolic)."""
    k1 = f(x, u, d_in, d_acc)
    k2 = f(x + 0.5 * ts * k1, u, d_in, d_acc)
    k3 = f(x + 0.5 * ts * k2, u, d_in, d_acc)
    k4 = f(x + ts * k3, u, d_in, d_acc)
    return x + ts / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def split_disturbance(disturbance: np.ndarray | None, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(d_in (4,), d_acc (6,)) of a disturbance estimate of model ``kind``."""
    d_in, d_acc = np.zeros(NU), np.zeros(ND_ACC)
    if kind == "input":
        d_in = np.asarray(disturbance, dtype=float)
    elif kind == "acceleration":
        d_acc = np.asarray(disturbance, dtype=float)
    elif kind == "input_lateral":
        d = np.asarray(disturbance, dtype=float)
        d_in = d[:NU]
        d_acc[:2] = d[NU:]
    return d_in, d_acc


__all__ = ["ND_ACC", "OMEGA_KNEE", "Linearization", "casadi_module", "rk4_step",
           "split_disturbance", "vector_field"]
