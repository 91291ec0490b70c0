"""Discrete LQR on the hover model (name ``lqr``): the textbook linear baseline.

The gain K (4 x 12) solves the discrete algebraic Riccati equation of the paper's hover model
(:func:`quad_mpc.linearization.hover_model`, ZOH at Ts) with diagonal weights
(:func:`scipy.linalg.solve_discrete_are`). Each step, with the state estimate x (the project's
Kalman filter) and the reference at t:

    u = u_ref - K (x - x_ref) - d_hat

where x_ref holds the reference position, velocity and yaw and the roll and pitch that give the
reference acceleration at hover (theta = -a_x / g, phi = a_y / g in the heading frame),
u_ref = (m (g - a_z), 0, 0, 0) and d_hat is the filter's input-disturbance estimate
(``disturbance_model: input`` or ``input_lateral``; offset-free), when
``disturbance_compensation`` is on; with ``input_lateral`` the estimated world-horizontal
acceleration (a side force) is taken off the reference acceleration as well. Positions
and velocities are taken in the heading frame (rotated by the current yaw), where the hover
model holds at any yaw. The command is clipped to the input bounds, as the MPC's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg

from quad_sim.config.base import Flag, Real, Schema, quantity
from quad_mpc.controllers.base import StateFeedbackController
from quad_mpc.heading import wrap
from quad_mpc.linearization import hover_model
from quad_sim.errors import ConfigError
from quad_sim.state import PHI, PSI, THETA

Triple = tuple[Real, Real, Real]


def _positive_triple(description: str, default: tuple, unit: str) -> Any:
    return quantity(default, description, unit, min_length=3, max_length=3)


class LqrSettings(Schema):
    """Diagonal LQR weights: Q on the state error, R on the input."""

    position_weight: Triple = _positive_triple("Q on x, y, z error", (10.0, 10.0, 20.0),
                                               "1/m^2")
    velocity_weight: Triple = _positive_triple("Q on vx, vy, vz error", (2.0, 2.0, 2.0),
                                               "s^2/m^2")
    attitude_weight: Triple = _positive_triple("Q on phi, theta, psi error", (1.0, 1.0, 10.0),
                                               "1/rad^2")
    rate_weight: Triple = _positive_triple("Q on p, q, r error", (0.01, 0.01, 0.01),
                                           "s^2/rad^2")
    input_weight: tuple[Real, Real, Real, Real] = quantity(
        (0.1, 10.0, 10.0, 10.0), "R on u1, u2, u3 [1/N^2] and u4 [1/(N m)^2]", "SI",
        min_length=4, max_length=4)
    disturbance_compensation: Flag = quantity(True, "subtract the filter's input-disturbance "
                                              "estimate (offset-free)")
    max_tilt: Real = quantity(0.5, "limit on the roll and pitch of x_ref", "rad", gt=0.0,
                              le=1.4)


class HoverLqr(StateFeedbackController):
    """LQR on the hover model (module docstring).

    Examples
    --------
    >>> from quad_sim.params import VehicleParams
    >>> lqr = HoverLqr(VehicleParams(), 0.02)
    >>> lqr.gain.shape
    (4, 12)
    """

    Settings = LqrSettings

    def __init__(self, vehicle: Any, Ts: float, settings: Any = None, **context: Any) -> None:
        super().__init__(vehicle, Ts, settings, **context)
        s = self.settings
        weights = [*s.position_weight, *s.velocity_weight, *s.attitude_weight, *s.rate_weight]
        if min(weights) < 0.0 or min(s.input_weight) <= 0.0:
            raise ConfigError("lqr: state weights must be >= 0 and input weights > 0, got "
                              f"Q {weights}, R {list(s.input_weight)}")
        model = hover_model(vehicle, self.Ts)
        q, r = np.diag(weights), np.diag(s.input_weight)
        try:
            p = scipy.linalg.solve_discrete_are(model.Ad, model.Bd, q, r)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ConfigError(f"lqr: no stabilizing solution for these weights ({exc})") \
                from None
        bd = model.Bd
        self.gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ model.Ad)

    def control(self, t: float, x_hat: np.ndarray, d_hat: np.ndarray,
                reference: Any) -> np.ndarray:
        ref = self.target(t, x_hat, reference)
        g, s = self.vehicle.gravity, self.settings
        psi = float(x_hat[PSI])
        c, sn = math.cos(psi), math.sin(psi)
        rot = np.array([[c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]])   # world -> heading
        wanted = np.array(ref["acceleration"], dtype=float)
        compensate = s.disturbance_compensation and self.disturbance_model in ("input",
                                                                               "input_lateral")
        if compensate and self.disturbance_model == "input_lateral":
            wanted[0:2] -= d_hat[4:6]   # a world-horizontal acceleration (a side force) cancelled
        acc = rot @ wanted
        err = np.array(x_hat, dtype=float)
        err[0:3] = rot @ (x_hat[0:3] - ref["position"])
        err[3:6] = rot @ (x_hat[3:6] - ref["velocity"])
        tilt = s.max_tilt
        err[PHI] -= min(max(acc[1] / g, -tilt), tilt)
        err[THETA] -= min(max(-acc[0] / g, -tilt), tilt)
        err[PSI] = wrap(psi - ref["yaw"])
        err[11] -= ref["yaw_rate"]
        u = np.array([self.vehicle.mass * (g - acc[2]), 0.0, 0.0, 0.0]) - self.gain @ err
        if compensate:
            u -= d_hat[0:4]   # the input bias, in units of u
        return u


__all__ = ["HoverLqr", "LqrSettings"]
