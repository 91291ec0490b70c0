"""Compiled RK4 sub-steps of :class:`quad_sim.plant.Plant` (numba), the same numbers bit for bit.

The plant's physics is written once, on plain Python floats, in :mod:`quad_sim.plant`
(``make_float_derivative``, ``rk4_substep``, the motor lag and the drive of ``Plant._drive``).
This module compiles the very same expressions, in the same order, with numba: no fast-math,
so LLVM neither reassociates nor fuses a multiply and an add, and ``math.sin``, ``math.cos``
and ``math.sqrt`` are the C library's, which CPython's ``math`` calls too. One call integrates
all the sub-steps of a ``plant.step`` whose drive needs no Python callable (no time-varying
input disturbance or wrench: constant ones are folded in beforehand), with or without the
motor lag. ``test/core/quad_sim/test_plant_kernel.py`` checks it against the Python loop bit
for bit (random states, saturating inputs, lag, constant disturbances and wrenches, wrapped
angles).

Why numba: a 1 ms sub-step costs about 3.7 us in Python (call and tuple overhead of some 150
float operations) and about 0.2 us compiled (``bench/bench_plant.py``). Why only after a while
(:mod:`quad_sim.plant` loads this module lazily, see ``Plant``'s ``compiled``): importing
numba and loading these kernels from its on-disk cache (``cache=True``, next to this file or in
``NUMBA_CACHE_DIR``) costs a process 0.3-0.5 s (``bench/bench_plant.py``), the Python loop's
time for some 100,000 sub-steps (100 simulated seconds at 1 ms); compiling them afresh, the
first time on a machine, a few seconds. A short-lived process (one ROS run's ``sim_node``) is
faster without; a realtime ``sim_node`` never switches (the load would stall its clock).

Importing this module imports numba (ImportError without it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: Layout of the coefficient vector the kernels take (see :func:`coefficients`).
COEFFICIENTS = ("m", "g", "ix", "iy", "iz", "ktx", "kty", "ktz", "krx", "kry", "krz",
                "iyz", "izx", "ixy", "kf", "km", "l", "ir", "theta_limit")


def coefficients(params, theta_limit: float) -> np.ndarray:
    """The vehicle's constants as the kernels take them, computed as the Python plant does."""
    ix, iy, iz = params.inertia
    return np.array([params.mass, params.gravity, ix, iy, iz, *params.kt, *params.kr,
                     iy - iz, iz - ix, ix - iy, params.kf, params.km, params.arm_length,
                     params.rotor_inertia, theta_limit])


@njit(cache=True)
def _wrap(angle):
    """``quad_sim.plant.wrap_angle``."""
    if -_PI < angle <= _PI:
        return angle
    a = angle - _TWO_PI * round(angle / _TWO_PI)
    if a > _PI:
        a -= _TWO_PI
    elif a <= -_PI:
        a += _TWO_PI
    return a


@njit(cache=True)
def _derivative(c, vx, vy, vz, phi, theta, psi, p, q, r, u1, fx, fy, fz, mx, my, mz, hr):
    """``make_float_derivative``'s f, expression for expression."""
    m, g = c[0], c[1]
    ix, iy, iz = c[2], c[3], c[4]
    ktx, kty, ktz = c[5], c[6], c[7]
    krx, kry, krz = c[8], c[9], c[10]
    iyz, izx, ixy = c[11], c[12], c[13]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    ax = (-u1 * (cphi * sth * cpsi + sphi * spsi) - ktx * vx + fx) / m
    ay = (-u1 * (cphi * sth * spsi - sphi * cpsi) - kty * vy + fy) / m
    az = (-u1 * cphi * cth - ktz * vz + fz) / m + g
    pdot = (mx + iyz * q * r - q * hr - krx * p) / ix
    qdot = (my + izx * p * r + p * hr - kry * q) / iy
    rdot = (mz + ixy * p * q - krz * r) / iz
    t = q * sphi + r * cphi
    return (ax, ay, az, p + t * sth / cth, q * cphi - r * sphi, t / cth, pdot, qdot, rdot)


@njit(cache=True)
def _drive(c, w1, w2, w3, w4, wr):
    """``Plant._drive``: Omega_i^2 and the external wrench -> the drive (8,)."""
    kf, km, l, ir = c[14], c[15], c[16], c[17]
    out = np.empty(8)
    out[0] = kf * (w1 + w2 + w3 + w4)
    out[1], out[2], out[3] = wr[0], wr[1], wr[2]
    out[4] = l * (kf * (w4 - w2)) + wr[3]
    out[5] = l * (kf * (w1 - w3)) + wr[4]
    out[6] = km * (w1 - w2 + w3 - w4) + wr[5]
    out[7] = ir * (-math.sqrt(w1) + math.sqrt(w2) - math.sqrt(w3) + math.sqrt(w4))
    return out


@njit(cache=True)
def _rk4(c, s, h, da, db, dc):
    """``rk4_substep`` on the state array s (12,), in place."""
    x, y, z, vx, vy, vz, phi, th, psi, p, q, r = (s[0], s[1], s[2], s[3], s[4], s[5], s[6],
                                                  s[7], s[8], s[9], s[10], s[11])
    hh = 0.5 * h
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = _derivative(
        c, vx, vy, vz, phi, th, psi, p, q, r, da[0], da[1], da[2], da[3], da[4], da[5], da[6],
        da[7])
    vx1, vy1, vz1 = vx + hh * a0, vy + hh * a1, vz + hh * a2
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = _derivative(
        c, vx1, vy1, vz1, phi + hh * a3, th + hh * a4, psi + hh * a5,
        p + hh * a6, q + hh * a7, r + hh * a8, db[0], db[1], db[2], db[3], db[4], db[5], db[6],
        db[7])
    vx2, vy2, vz2 = vx + hh * b0, vy + hh * b1, vz + hh * b2
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = _derivative(
        c, vx2, vy2, vz2, phi + hh * b3, th + hh * b4, psi + hh * b5,
        p + hh * b6, q + hh * b7, r + hh * b8, db[0], db[1], db[2], db[3], db[4], db[5], db[6],
        db[7])
    vx3, vy3, vz3 = vx + h * c0, vy + h * c1, vz + h * c2
    d0, d1, d2, d3, d4, d5, d6, d7, d8 = _derivative(
        c, vx3, vy3, vz3, phi + h * c3, th + h * c4, psi + h * c5,
        p + h * c6, q + h * c7, r + h * c8, dc[0], dc[1], dc[2], dc[3], dc[4], dc[5], dc[6],
        dc[7])
    h6 = h / 6.0
    s[0] = x + h6 * (vx + 2.0 * (vx1 + vx2) + vx3)
    s[1] = y + h6 * (vy + 2.0 * (vy1 + vy2) + vy3)
    s[2] = z + h6 * (vz + 2.0 * (vz1 + vz2) + vz3)
    s[3] = vx + h6 * (a0 + 2.0 * (b0 + c0) + d0)
    s[4] = vy + h6 * (a1 + 2.0 * (b1 + c1) + d1)
    s[5] = vz + h6 * (a2 + 2.0 * (b2 + c2) + d2)
    s[6] = phi + h6 * (a3 + 2.0 * (b3 + c3) + d3)
    s[7] = th + h6 * (a4 + 2.0 * (b4 + c4) + d4)
    s[8] = psi + h6 * (a5 + 2.0 * (b5 + c5) + d5)
    s[9] = p + h6 * (a6 + 2.0 * (b6 + c6) + d6)
    s[10] = q + h6 * (a7 + 2.0 * (b7 + c7) + d7)
    s[11] = r + h6 * (a8 + 2.0 * (b8 + c8) + d8)


@njit(cache=True)
def integrate(c, s, n, h, drive, lag_w, w_target, wr, e_half, e_full, lagged):
    """n sub-steps of ``Plant._integrate`` with a drive needing no Python callable.

    Parameters
    ----------
    c : ndarray, shape (19,)
        :func:`coefficients`.
    s : ndarray, shape (12,)
        State at the start (angles wrapped); overwritten with the state at the end, or at the
        sub-step that left the validity region.
    n : int
        Sub-steps.
    h : float
        Sub-step [s].
    drive : ndarray, shape (8,)
        Without the lag: the drive of every stage (constant over the call).
    lag_w : ndarray, shape (4,)
        With the lag: Omega_i^2 at the start; overwritten with their value at the end.
    w_target : ndarray, shape (4,)
        With the lag: the saturated command Omega_i^2 (held).
    wr : ndarray, shape (6,)
        Constant external wrench (force NED, torque FRD).
    e_half, e_full : float
        The lag's decay over half and a whole sub-step.
    lagged : bool
        Motor lag on.

    Returns
    -------
    int
        -1 after n sub-steps, else the index (0-based) of the sub-step at whose end
        |theta| reached the limit (s is the state then).
    """
    limit = c[18]
    t1, t2, t3, t4 = w_target[0], w_target[1], w_target[2], w_target[3]
    drive_a = drive
    drive_b = drive
    drive_c = drive
    for k in range(n):
        if lagged:
            a1, a2, a3, a4 = lag_w[0], lag_w[1], lag_w[2], lag_w[3]
            b1, b2 = t1 + (a1 - t1) * e_half, t2 + (a2 - t2) * e_half
            b3, b4 = t3 + (a3 - t3) * e_half, t4 + (a4 - t4) * e_half
            f1, f2 = t1 + (a1 - t1) * e_full, t2 + (a2 - t2) * e_full
            f3, f4 = t3 + (a3 - t3) * e_full, t4 + (a4 - t4) * e_full
            drive_a = drive_c if k > 0 else _drive(c, a1, a2, a3, a4, wr)
            drive_b = _drive(c, b1, b2, b3, b4, wr)
            drive_c = _drive(c, f1, f2, f3, f4, wr)
            lag_w[0], lag_w[1], lag_w[2], lag_w[3] = f1, f2, f3, f4
        _rk4(c, s, h, drive_a, drive_b, drive_c)
        theta = s[7]
        if not -limit < theta < limit:
            return k
        phi, psi = s[6], s[8]
        if phi > _PI or phi <= -_PI or psi > _PI or psi <= -_PI:
            s[6] = _wrap(phi)
            s[8] = _wrap(psi)
    return -1


__all__ = ["COEFFICIENTS", "coefficients", "integrate"]
