"""An independent formulation of the quadcopter, used only to cross-check the plant in tests.

Differences from ``quad_sim.dynamics`` / ``quad_sim.plant`` on purpose (same physics, different
route to it):

* attitude is a rotation matrix R (body FRD -> world NED) with ``R' = R [w]x``, built from
  elementary rotations; Euler angles only appear when converting in and out;
* forces and moments are summed rotor by rotor from the rotor positions, thrust directions,
  spin directions and reaction torques (not from the mixer formulas), and the mixer inverse is a
  linear solve of the allocation matrix built from that geometry;
* gyroscopics come from the total angular momentum ``H = I w + sum_i Ir Omega_i s_i e3``
  (``s_i`` the spin direction of rotor i along +z body);
* the motor lag, if any, is an ODE state; integration is scipy's adaptive DOP853.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from quad_sim.params import VehicleParams

# Rotor i position / arm length in body FRD ('+' layout): front, right, back, left.
ROTOR_DIRECTIONS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                             [0.0, -1.0, 0.0]])
# Spin direction of each rotor along +z body: rotors 1 and 3 spin about -z body, so their
# reaction torque on the airframe is about +z (eq. 4: u4 = kM (W1 - W2 + W3 - W4)).
SPIN = np.array([-1.0, 1.0, -1.0, 1.0])


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def euler_to_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """ZYX Euler angles -> R = Rz(psi) Ry(theta) Rx(phi) (body -> world)."""
    return _rz(psi) @ _ry(theta) @ _rx(phi)


def matrix_to_euler(rot: np.ndarray) -> tuple[float, float, float]:
    """R -> ZYX Euler (phi, theta, psi), theta in [-pi/2, pi/2]."""
    theta = -math.asin(max(-1.0, min(1.0, rot[2, 0])))
    phi = math.atan2(rot[2, 1], rot[2, 2])
    psi = math.atan2(rot[1, 0], rot[0, 0])
    return phi, theta, psi


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class RotMatQuad:
    """Rotor-level rigid-body model with rotation-matrix attitude.

    Parameters
    ----------
    params : VehicleParams
    """

    def __init__(self, params: VehicleParams) -> None:
        self.p = params
        self.positions = params.arm_length * ROTOR_DIRECTIONS
        self.inertia = np.diag(params.inertia)
        self.allocation = self._allocation_matrix()

    def _allocation_matrix(self) -> np.ndarray:
        """Matrix A with u = A @ Omega^2, from the geometry (u2 = Mx / l, u3 = My / l)."""
        p = self.p
        cols = []
        for pos, spin in zip(self.positions, SPIN):
            thrust = np.array([0.0, 0.0, -p.kf])            # per unit Omega^2, along -z body
            moment = np.cross(pos, thrust) + np.array([0.0, 0.0, -spin * p.km])
            cols.append([p.kf, moment[0] / p.arm_length, moment[1] / p.arm_length, moment[2]])
        return np.array(cols).T

    def motor_command(self, u: Sequence[float]) -> np.ndarray:
        """Commanded u -> saturated Omega_i^2 (linear solve, then per-motor clip)."""
        w = np.linalg.solve(self.allocation, np.asarray(u, dtype=float))
        return np.clip(w, 0.0, self.p.omega_max ** 2)

    def rhs(self, state: np.ndarray, w_cmd: np.ndarray, force: np.ndarray,
            torque: np.ndarray, lag: bool) -> np.ndarray:
        p = self.p
        v = state[3:6]
        rot = state[6:15].reshape(3, 3)
        w = state[15:18]
        omega_sq = state[18:22] if lag else w_cmd
        omega_sq_pos = np.maximum(omega_sq, 0.0)
        f_body = np.zeros(3)
        m_body = np.zeros(3)
        h_rotors = np.zeros(3)
        for pos, spin, wsq in zip(self.positions, SPIN, omega_sq):
            thrust = np.array([0.0, 0.0, -p.kf * wsq])
            f_body += thrust
            m_body += np.cross(pos, thrust)
            m_body[2] += -spin * p.km * wsq
        h_rotors[2] = p.rotor_inertia * float(SPIN @ np.sqrt(omega_sq_pos))
        acc = (rot @ f_body + np.array([0.0, 0.0, p.mass * p.gravity])
               - np.asarray(p.kt) * v + force) / p.mass
        rot_dot = rot @ _hat(w)
        angular_momentum = self.inertia @ w + h_rotors
        w_dot = np.linalg.solve(self.inertia, m_body + torque - np.asarray(p.kr) * w
                                - np.cross(w, angular_momentum))
        out = [v, acc, rot_dot.ravel(), w_dot]
        if lag:
            out.append((w_cmd - omega_sq) / p.motor_time_constant)
        return np.concatenate(out)

    def simulate(self, x0: Sequence[float], inputs: Sequence[Sequence[float]], segment: float,
                 force: Sequence[float] = (0, 0, 0), torque: Sequence[float] = (0, 0, 0),
                 rtol: float = 1e-12, atol: float = 1e-12) -> np.ndarray:
        """Integrate with each input held for ``segment`` seconds; states at segment ends.

        Returns
        -------
        ndarray, shape (len(inputs), 12)
            12-state vectors (ZYX Euler) at the end of each segment.
        """
        lag = self.p.motor_time_constant > 0.0
        x0 = np.asarray(x0, dtype=float)
        rot0 = euler_to_matrix(*x0[6:9])
        state = np.concatenate([x0[0:6], rot0.ravel(), x0[9:12]])
        if lag:
            state = np.concatenate([state, self.motor_command(inputs[0])])
        force, torque = np.asarray(force, float), np.asarray(torque, float)
        out = []
        for u in inputs:
            w_cmd = self.motor_command(u)
            sol = solve_ivp(lambda t, s: self.rhs(s, w_cmd, force, torque, lag),
                            (0.0, segment), state, method="DOP853", rtol=rtol, atol=atol)
            state = sol.y[:, -1]
            rot = state[6:15].reshape(3, 3)
            out.append(np.concatenate([state[0:6], matrix_to_euler(rot), state[15:18]]))
        return np.array(out)
