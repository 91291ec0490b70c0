"""Linear models of the plant: analytic Jacobians, exact ZOH discretization, output matrices.

The controller and the estimator both work on deviations from an operating point,
``dx = x - x_op`` and ``du = u - u_op`` (paper eqs. 15-18), with the linear model

    d/dt dx = A dx + B du                   (continuous, Jacobians of the plant's own f)
    dx[k+1] = Ad dx[k] + Bd du[k]           (exact zero-order hold at Ts)

where ``f`` is :func:`quad_sim.dynamics.continuous_dynamics`, i.e. the same vector field the
plant integrates, gyroscopic terms included. Inside the motor limits the motor saturation is
inactive and the residual rotor speed is ``Omega_r(u) = -W1 + W2 - W3 + W4`` with
``W_i = sqrt(Omega_i^2(u))`` from the (linear) inverse mixer, so ``dOmega_r/du`` is analytic.

The paper prints an 11-element linearization point in section 4 (a typo); we linearize at hover
(``u1 = m g``) at a chosen yaw and position, see :func:`hover_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from quad_sim.dynamics import inverse_mixer
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.state import (NU, NX, PHI, POSITION, PSI, STATE_NAMES, THETA, VX, VY, VZ, P, Q,
                            R)

DISTURBANCE_MODELS = ("none", "input", "acceleration", "input_lateral", "output")
"""Disturbance models shared by the estimator and the MPC (see :func:`disturbance_matrices`)."""

#: Number of world-horizontal acceleration states of the ``"input_lateral"`` model (dvx, dvy).
LATERAL = 2


# ---------------------------------------------------------------------------- helpers
def _float_array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``; a ConfigError (not numpy's TypeError/ValueError/
    OverflowError) for a dict, a string, a ragged list or an integer beyond float range."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be an array of numbers, got {value!r}") from None


def _float(name: str, value: Any) -> float:
    """``float(value)``, with a ConfigError for anything that is not a number."""
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None


def _vector(name: str, value: Sequence[float], size: int) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be a sequence of {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise ConfigError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ConfigError(f"{name} must be finite, got {v}")
    return v


def _indices(name: str, value: Sequence[int]) -> tuple[int, ...]:
    try:
        idx = tuple(int(i) for i in value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be a sequence of state indices, got {value!r}") from None
    if not idx:
        raise ConfigError(f"{name} must not be empty")
    if len(set(idx)) != len(idx) or any(not 0 <= i < NX for i in idx):
        raise ConfigError(f"{name} must be distinct state indices in 0..{NX - 1} "
                          f"({', '.join(f'{i} {n}' for i, n in enumerate(STATE_NAMES))}), "
                          f"got {value!r}")
    return idx


def selection_matrix(indices: Sequence[int], size: int = NX) -> np.ndarray:
    """Rows of the identity: ``C @ x == x[indices]``, shape (len(indices), size)."""
    c = np.zeros((len(indices), size))
    c[np.arange(len(indices)), list(indices)] = 1.0
    return c


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def mixer_inverse_matrix(params: VehicleParams) -> np.ndarray:
    """The inverse mixer as a matrix: ``Omega^2 = Minv @ u``, shape (4, 4) [rad^2/s^2 per N]."""
    return np.column_stack([inverse_mixer(e, params) for e in np.eye(NU)])


# ---------------------------------------------------------------------------- Jacobians
def jacobians(x_op: Sequence[float], u_op: Sequence[float],
              params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians of ``continuous_dynamics`` at an operating point.

    Parameters
    ----------
    x_op : array_like, shape (12,)
        Operating state (NED/FRD, SI). Any point with ``|theta| < pi/2``; it need not be an
        equilibrium (the Jacobian is then that of a first-order Taylor expansion).
    u_op : array_like, shape (4,)
        Operating *commanded* input (N, N, N, N m). Every rotor must be strictly inside
        ``0 < Omega_i^2 < omega_max^2`` so that the motor saturation is inactive and
        ``Omega_r(u)`` is differentiable.
    params : VehicleParams

    Returns
    -------
    A : ndarray, shape (12, 12)
        df/dx [1/s and mixed SI units].
    B : ndarray, shape (12, 4)
        df/du.

    Raises
    ------
    ConfigError
        Wrong shapes, non-finite values or a rotor at/over its limits at ``u_op``.
    ModelValidityError
        ``|theta| >= pi/2`` (Euler-angle singularity).
    """
    x = _vector("x_op", x_op, NX)
    u = _vector("u_op", u_op, NU)
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = x
    u1 = u[0]
    if math.cos(theta) <= 1e-9:
        raise ModelValidityError(f"theta = {theta} rad is at the Euler singularity |theta| = pi/2")

    w_sq = inverse_mixer(u, params)
    if np.any(w_sq <= 0.0) or np.any(w_sq >= params.omega_max ** 2):
        raise ConfigError(
            f"u_op = {u} puts a rotor at or beyond its limits (Omega_i^2 = {w_sq}, allowed "
            f"strictly inside (0, {params.omega_max ** 2:g}) rad^2/s^2): the saturation would be "
            "active and Omega_r not differentiable")
    w = np.sqrt(w_sq)
    omega_r = -w[0] + w[1] - w[2] + w[3]
    # dOmega_r/du = sum_i s_i / (2 W_i) dOmega_i^2/du with signs s = (-1, 1, -1, 1).
    signs = np.array([-1.0, 1.0, -1.0, 1.0])
    domega_r_du = (signs / (2.0 * w)) @ mixer_inverse_matrix(params)

    m, arm = params.mass, params.arm_length
    ix, iy, iz = params.inertia
    ktx, kty, ktz = params.kt
    krx, kry, krz = params.kr
    ir = params.rotor_inertia
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    tth = sth / cth

    a = np.zeros((NX, NX))
    b = np.zeros((NX, NU))

    # Position kinematics: d(x, y, z)/dt = (vx, vy, vz).
    a[0, VX] = a[1, VY] = a[2, VZ] = 1.0

    # Translational dynamics, thrust direction R e3 (body -z is "up").
    rx = cphi * sth * cpsi + sphi * spsi          # x component of R e3
    ry = cphi * sth * spsi - sphi * cpsi          # y component of R e3
    rz = cphi * cth                               # z component of R e3
    a[VX, VX] = -ktx / m
    a[VX, PHI] = -u1 * (-sphi * sth * cpsi + cphi * spsi) / m
    a[VX, THETA] = -u1 * (cphi * cth * cpsi) / m
    a[VX, PSI] = -u1 * (-cphi * sth * spsi + sphi * cpsi) / m
    b[VX, 0] = -rx / m
    a[VY, VY] = -kty / m
    a[VY, PHI] = -u1 * (-sphi * sth * spsi - cphi * cpsi) / m
    a[VY, THETA] = -u1 * (cphi * cth * spsi) / m
    a[VY, PSI] = -u1 * (cphi * sth * cpsi + sphi * spsi) / m
    b[VY, 0] = -ry / m
    a[VZ, VZ] = -ktz / m
    a[VZ, PHI] = u1 * sphi * cth / m
    a[VZ, THETA] = u1 * cphi * sth / m
    b[VZ, 0] = -rz / m

    # ZYX Euler kinematics, with t = q sin(phi) + r cos(phi).
    t = q * sphi + r * cphi
    dt_dphi = q * cphi - r * sphi
    a[PHI, PHI] = dt_dphi * tth
    a[PHI, THETA] = t / cth ** 2
    a[PHI, P] = 1.0
    a[PHI, Q] = sphi * tth
    a[PHI, R] = cphi * tth
    a[THETA, PHI] = -q * sphi - r * cphi
    a[THETA, Q] = cphi
    a[THETA, R] = -sphi
    a[PSI, PHI] = dt_dphi / cth
    a[PSI, THETA] = t * sth / cth ** 2
    a[PSI, Q] = sphi / cth
    a[PSI, R] = cphi / cth

    # Rotational dynamics with the gyroscopic moment of the rotors.
    a[P, P] = -krx / ix
    a[P, Q] = ((iy - iz) * r - ir * omega_r) / ix
    a[P, R] = (iy - iz) * q / ix
    b[P, :] = -ir * q * domega_r_du / ix
    b[P, 1] += arm / ix
    a[Q, P] = ((iz - ix) * r + ir * omega_r) / iy
    a[Q, Q] = -kry / iy
    a[Q, R] = (iz - ix) * p / iy
    b[Q, :] = ir * p * domega_r_du / iy
    b[Q, 2] += arm / iy
    a[R, P] = (ix - iy) * q / iz
    a[R, Q] = (ix - iy) * p / iz
    a[R, R] = -krz / iz
    b[R, 3] = 1.0 / iz

    del vx, vy, vz  # the drag is linear: velocities do not enter any partial derivative
    return a, b


def discretize(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization via the matrix exponential.

    ``expm([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]]``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    Ts : float
        Sampling period [s], > 0.

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, m)
    """
    a = _float_array("discretize: A", A)
    b = _float_array("discretize: B", B)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or b.ndim != 2 or b.shape[0] != a.shape[0]:
        raise ConfigError(f"discretize needs A (n, n) and B (n, m), got {a.shape} and {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError("discretize: A and B must be finite")
    try:
        ts = float(Ts)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"sampling period Ts must be a number [s], got {Ts!r}") from None
    if not (math.isfinite(ts) and ts > 0.0):
        raise ConfigError(f"sampling period Ts must be finite and > 0 s, got {Ts!r}")
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = scipy.linalg.expm(aug * ts)
    return e[:n, :n].copy(), e[:n, n:].copy()


# ---------------------------------------------------------------------------- the model
@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linearized, discretized plant model around one operating point (arrays read-only).

    Attributes
    ----------
    A, B : ndarray, shapes (12, 12), (12, 4)
        Continuous-time Jacobians of the plant's vector field at (x_op, u_op).
    Ad, Bd : ndarray, shapes (12, 12), (12, 4)
        Exact ZOH discretization at Ts.
    Ts : float
        Sampling period [s].
    x_op : ndarray, shape (12,)
        Operating state. ``f(x_op, u_op)`` is 0 at hover (then the deviation model is exact to
        first order with no affine term).
    u_op : ndarray, shape (4,)
        Operating commanded input (N, N, N, N m).
    C_track : ndarray, shape (len(tracked), 12)
        Selects the tracked outputs (default x, y, z, psi).
    C_meas : ndarray, shape (len(measured), 12)
        Selects the measured outputs (default x, y, z, phi, theta, psi).
    tracked, measured : tuple of int
        The state indices behind C_track and C_meas.
    """

    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Ts: float
    x_op: np.ndarray
    u_op: np.ndarray
    C_track: np.ndarray
    C_meas: np.ndarray
    tracked: tuple[int, ...]
    measured: tuple[int, ...]

    def __post_init__(self) -> None:
        shapes = {"A": (NX, NX), "B": (NX, NU), "Ad": (NX, NX), "Bd": (NX, NU),
                  "x_op": (NX,), "u_op": (NU,)}
        for name, shape in shapes.items():
            v = _float_array(f"LinearModel.{name}", getattr(self, name))
            if v.shape != shape or not np.all(np.isfinite(v)):
                raise ConfigError(f"LinearModel.{name} must be finite with shape {shape}, "
                                  f"got shape {v.shape}")
            object.__setattr__(self, name, _readonly(v))
        ts = _float("LinearModel.Ts", self.Ts)
        if not (math.isfinite(ts) and ts > 0.0):
            raise ConfigError(f"LinearModel.Ts must be finite and > 0 s, got {self.Ts!r}")
        object.__setattr__(self, "Ts", ts)
        for name, cname in (("tracked", "C_track"), ("measured", "C_meas")):
            idx = _indices(name, getattr(self, name))
            object.__setattr__(self, name, idx)
            c = _float_array(f"LinearModel.{cname}", getattr(self, cname))
            if c.shape != (len(idx), NX) or not np.array_equal(c, selection_matrix(idx)):
                raise ConfigError(f"LinearModel.{cname} must be the selection matrix of "
                                  f"{name} = {idx}")
            object.__setattr__(self, cname, _readonly(c))

    @property
    def nx(self) -> int:
        """Number of states (12)."""
        return NX

    @property
    def nu(self) -> int:
        """Number of inputs (4)."""
        return NU


def linear_model(x_op: Sequence[float], u_op: Sequence[float], params: VehicleParams, ts: float,
                 tracked: Sequence[int] = (0, 1, 2, PSI),
                 measured: Sequence[int] = (0, 1, 2, PHI, THETA, PSI)) -> LinearModel:
    """Linearize ``continuous_dynamics`` at (x_op, u_op) and discretize at ``ts``.

    Parameters
    ----------
    x_op : array_like, shape (12,)
    u_op : array_like, shape (4,)
    params : VehicleParams
    ts : float
        Sampling period [s].
    tracked, measured : sequence of int
        State indices of the tracked and measured outputs.

    Returns
    -------
    LinearModel
    """
    ts = _float("sampling period Ts", ts)
    a, b = jacobians(x_op, u_op, params)
    ad, bd = discretize(a, b, ts)
    tracked = _indices("tracked", tracked)
    measured = _indices("measured", measured)
    return LinearModel(A=a, B=b, Ad=ad, Bd=bd, Ts=ts, x_op=_float_array("x_op", x_op),
                       u_op=_float_array("u_op", u_op), C_track=selection_matrix(tracked),
                       C_meas=selection_matrix(measured), tracked=tracked, measured=measured)


def hover_model(params: VehicleParams, Ts: float, yaw: float = 0.0,
                position: Sequence[float] = (0.0, 0.0, 0.0),
                tracked: Sequence[int] = (0, 1, 2, PSI),
                measured: Sequence[int] = (0, 1, 2, PHI, THETA, PSI)) -> LinearModel:
    """The paper's model: linearized at hover (u = (m g, 0, 0, 0)) at a given yaw and position.

    Parameters
    ----------
    params : VehicleParams
    Ts : float
        Sampling period [s] (the paper: 0.25 s).
    yaw : float
        Yaw angle of the operating point [rad].
    position : array_like, shape (3,)
        Position of the operating point in NED [m] (the dynamics do not depend on it; it only
        sets the origin of the deviation coordinates).
    tracked, measured : sequence of int
        State indices of the tracked outputs (default x, y, z, psi) and of the measured outputs
        (default x, y, z, phi, theta, psi).

    Returns
    -------
    LinearModel
    """
    pos = _vector("position", position, 3)
    yaw = _float("yaw", yaw)
    if not math.isfinite(yaw):
        raise ConfigError(f"yaw must be finite, got {yaw!r}")
    x_op = np.zeros(NX)
    x_op[POSITION] = pos
    x_op[PSI] = yaw
    u_op = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    return linear_model(x_op, u_op, params, Ts, tracked, measured)


# ---------------------------------------------------------------------------- disturbances
def disturbance_matrices(model: LinearModel, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """How a constant disturbance d enters the discrete model.

    ``dx[k+1] = Ad dx[k] + Bd du[k] + Ed d``,  ``dy[k] = C_meas dx[k] + Cd d``.

    Parameters
    ----------
    model : LinearModel
    kind : {"none", "input", "acceleration", "input_lateral", "output"}
        ``"input"``: d (4) adds to the commanded input (Ed = Bd, units of u);
        ``"acceleration"``: d (6) adds to (dvx, dvy, dvz)/dt [m/s^2] and (dp, dq, dr)/dt
        [rad/s^2], held constant over each sample (Ed from the same ZOH);
        ``"input_lateral"``: d (6) = the input disturbance (4, units of u) followed by a
        world-horizontal acceleration (dvx, dvy)/dt [m/s^2] (a side force / mass: wind). The
        input part covers thrust and torque offsets (input bias, mass error, a weak rotor), the
        lateral part what no input offset can: a steady horizontal force;
        ``"output"``: d (len(measured)) adds to the measured outputs (Ed = 0, Cd = I);
        ``"none"``: no disturbance states (nd = 0).

    Returns
    -------
    Ed : ndarray, shape (12, nd)
    Cd : ndarray, shape (len(measured), nd)
    """
    ny = len(model.measured)
    if kind == "none":
        return np.zeros((NX, 0)), np.zeros((ny, 0))
    if kind == "input":
        return np.array(model.Bd), np.zeros((ny, NU))
    if kind == "acceleration":
        e = selection_matrix((VX, VY, VZ, P, Q, R)).T
        _, ed = discretize(model.A, e, model.Ts)
        return ed, np.zeros((ny, 6))
    if kind == "input_lateral":
        _, ed = discretize(model.A, selection_matrix((VX, VY)).T, model.Ts)
        return np.hstack([model.Bd, ed]), np.zeros((ny, NU + LATERAL))
    if kind == "output":
        return np.zeros((NX, ny)), np.eye(ny)
    raise ConfigError(f"unknown disturbance model {kind!r}; allowed: {list(DISTURBANCE_MODELS)}")


def disturbance_size(model: LinearModel, kind: str) -> int:
    """Number of disturbance states nd of a model (see :func:`disturbance_matrices`)."""
    sizes = {"none": 0, "input": NU, "acceleration": 6, "input_lateral": NU + LATERAL,
             "output": len(model.measured)}
    if kind not in sizes:
        raise ConfigError(f"unknown disturbance model {kind!r}; allowed: "
                          f"{list(DISTURBANCE_MODELS)}")
    return sizes[kind]


__all__ = ["DISTURBANCE_MODELS", "LinearModel", "discretize", "disturbance_matrices",
           "disturbance_size", "hover_model", "jacobians", "linear_model",
           "mixer_inverse_matrix", "selection_matrix"]
