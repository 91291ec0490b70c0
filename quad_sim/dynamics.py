"""Nonlinear 6-DOF rigid-body dynamics of a '+' quadcopter, derived from Newton-Euler.

See ``docs/model.md`` for the derivation and each deviation from the paper's printed equations.
:func:`state_derivative` is the reference implementation of the equations of motion: the
plant's plain-float, compiled (numba) and vectorised forms are tested against it to rounding
(``test/core/quad_sim/test_equations_of_motion.py``), the controller's symbolic (CasADi) one in
``test/core/mpc/test_symbolic.py``.
Frames: world NED, body FRD, ZYX Euler angles (R = Rz(psi) Ry(theta) Rx(phi), body -> world).

Rotor layout ('+', FRD body axes): rotor 1 front (+x), 2 right (+y), 3 back (-x), 4 left (-y).
Eq. 4 (u4 = kM(W1 - W2 + W3 - W4)) means rotors 1 and 3 spin about -z_body and rotors 2 and 4
about +z_body, so the residual rotor speed along +z_body is
``Omega_r = -Omega1 + Omega2 - Omega3 + Omega4`` (Bouabdallah's convention).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quad_sim.params import VehicleParams


# ---------------------------------------------------------------------------- mixer
def mixer(omega_sq: Sequence[float], params: VehicleParams) -> np.ndarray:
    """Eqs. 1-4: squared rotor speeds -> inputs.

    Parameters
    ----------
    omega_sq : array_like, shape (4,)
        Squared rotor speeds Omega_i^2 [rad^2/s^2].
    params : VehicleParams

    Returns
    -------
    ndarray, shape (4,)
        u = (u1 [N], u2 [N], u3 [N], u4 [N m]).
    """
    w1, w2, w3, w4 = omega_sq
    kf, km = params.kf, params.km
    return np.array([kf * (w1 + w2 + w3 + w4), kf * (w4 - w2), kf * (w1 - w3),
                     km * (w1 - w2 + w3 - w4)])


def inverse_mixer(u: Sequence[float], params: VehicleParams) -> np.ndarray:
    """Inverse of eqs. 1-4: inputs -> squared rotor speeds (unsaturated, may be negative).

    Returns
    -------
    ndarray, shape (4,)
        Omega_i^2 [rad^2/s^2] for rotors 1..4.
    """
    u1, u2, u3, u4 = u
    a = u1 / params.kf          # W1 + W2 + W3 + W4
    b = u4 / params.km          # W1 - W2 + W3 - W4
    s13 = 0.5 * (a + b)         # W1 + W3
    s24 = 0.5 * (a - b)         # W2 + W4
    d13 = u3 / params.kf        # W1 - W3
    d42 = u2 / params.kf        # W4 - W2
    return np.array([0.5 * (s13 + d13), 0.5 * (s24 - d42), 0.5 * (s13 - d13),
                     0.5 * (s24 + d42)])


def saturate_motors(u: Sequence[float], params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """What the motors actually produce for a commanded u: per-motor clipping.

    Each Omega_i^2 from the inverse mixer is clipped to [0, omega_max^2] (per motor, not per u).

    Returns
    -------
    u_applied : ndarray, shape (4,)
        Inputs the saturated motors produce (N, N, N, N m).
    omega : ndarray, shape (4,)
        Rotor speeds Omega_i >= 0 [rad/s].
    """
    w = np.clip(inverse_mixer(u, params), 0.0, params.omega_max ** 2)
    return mixer(w, params), np.sqrt(w)


def residual_rotor_speed(omega: Sequence[float]) -> float:
    """Omega_r = -Omega1 + Omega2 - Omega3 + Omega4 [rad/s] (rotor spin along +z_body)."""
    return -omega[0] + omega[1] - omega[2] + omega[3]


# ---------------------------------------------------------------------------- dynamics
def state_derivative(x: Sequence[float], u: Sequence[float], params: VehicleParams,
                     omega_r: float = 0.0,
                     force: Sequence[float] = (0.0, 0.0, 0.0),
                     torque: Sequence[float] = (0.0, 0.0, 0.0),
                     wind: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Time derivative of the 12-state model for an *applied* input.

    Parameters
    ----------
    x : array_like, shape (12,)
        State (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r), SI units, NED/FRD.
    u : array_like, shape (4,)
        Applied inputs (u1 [N], u2 [N], u3 [N], u4 [N m]) -- already saturated.
    params : VehicleParams
    omega_r : float
        Residual rotor speed [rad/s] for the gyroscopic moment.
    force : array_like, shape (3,)
        External force in world NED [N] (e.g. wind).
    torque : array_like, shape (3,)
        External torque in body FRD [N m].
    wind : array_like, shape (3,)
        Velocity of the air, world NED [m/s]: the drag acts on the airspeed ``v - wind``
        (the reference form of :mod:`quad_sim.wind`; zero wind gives the same bits as none).

    Returns
    -------
    ndarray, shape (12,)
        dx/dt.
    """
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = x
    u1, u2, u3, u4 = u
    m, g, l = params.mass, params.gravity, params.arm_length
    ix, iy, iz = params.inertia
    ktx, kty, ktz = params.kt
    krx, kry, krz = params.kr
    ir = params.rotor_inertia

    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)

    # Translational: m a = R (0, 0, -u1) + m g e3 - kt (v - w) + F_ext  (thrust along -z_body;
    # the drag on the airspeed v - w).
    ax = (-u1 * (cphi * sth * cpsi + sphi * spsi) - ktx * (vx - wind[0]) + force[0]) / m
    ay = (-u1 * (cphi * sth * spsi - sphi * cpsi) - kty * (vy - wind[1]) + force[1]) / m
    az = (-u1 * cphi * cth - ktz * (vz - wind[2]) + force[2]) / m + g

    # Rotational (Euler): I w' = tau - w x I w - w x (0, 0, Ir Omega_r) - kr w + tau_ext.
    pdot = (l * u2 + (iy - iz) * q * r - ir * q * omega_r - krx * p + torque[0]) / ix
    qdot = (l * u3 + (iz - ix) * p * r + ir * p * omega_r - kry * q + torque[1]) / iy
    rdot = (u4 + (ix - iy) * p * q - krz * r + torque[2]) / iz

    # ZYX Euler kinematics.
    t = q * sphi + r * cphi
    phidot = p + t * sth / cth
    thetadot = q * cphi - r * sphi
    psidot = t / cth

    return np.array([vx, vy, vz, ax, ay, az, phidot, thetadot, psidot, pdot, qdot, rdot])


def continuous_dynamics(x: Sequence[float], u: Sequence[float],
                        params: VehicleParams) -> np.ndarray:
    """The plant's vector field f(x, u) for a *commanded* u: motors saturate, gyroscopics on.

    This is the function the controller linearizes (inside the motor limits the saturation is
    inactive, so its Jacobian is that of :func:`state_derivative` with Omega_r(u)).

    Returns
    -------
    ndarray, shape (12,)
    """
    u_applied, omega = saturate_motors(u, params)
    return state_derivative(x, u_applied, params, residual_rotor_speed(omega))


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body FRD -> world NED rotation R = Rz(psi) Ry(theta) Rx(phi), shape (3, 3)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    return np.array([
        [cth * cpsi, sphi * sth * cpsi - cphi * spsi, cphi * sth * cpsi + sphi * spsi],
        [cth * spsi, sphi * sth * spsi + cphi * cpsi, cphi * sth * spsi - sphi * cpsi],
        [-sth, sphi * cth, cphi * cth],
    ])


def hover_input(params: VehicleParams) -> np.ndarray:
    """Hover trim u_T = (m g, 0, 0, 0), shape (4,)."""
    return np.array([params.hover_thrust, 0.0, 0.0, 0.0])
