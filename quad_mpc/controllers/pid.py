"""Cascaded PID (name ``pid``): the structure of PX4's multicopter controllers.

Four loops, outer to inner, all at the control period Ts:

1. position P (``mc_pos_control``): v_sp = v_ref + Kp_pos (p_ref - p), speed-limited;
2. velocity PID: a_sp = a_ref + Kp_vel e_v + Ki_vel int(e_v) + Kd_vel d(e_v)/dt, the
   horizontal part limited to the tilt limit; thrust vector F = m (a_sp - g e_z) (NED, e_z
   down) gives the total thrust |F| and, with the reference yaw, the attitude setpoint;
3. attitude P (``mc_att_control``): rate_sp = Kp_att (att_sp - att) + yaw-rate feed-forward,
   rate-limited;
4. body-rate PID (``mc_rate_control``): torque = I (Kp_rate e_w + Ki_rate int(e_w) +
   Kd_rate d(e_w)/dt) + w x I w, mapped to u2 = tau_x / l, u3 = tau_y / l, u4 = tau_z.

Anti-windup (as PX4): the integrators are clamped to ``*_integral_limit`` and stop integrating
in a direction where the command saturated the input bounds (conditional integration). The
command is clipped to the same input bounds as the MPC's (``vehicle.input_bounds()``).
Feed-forward: the reference velocity, acceleration and yaw rate, and the model's drag and
gyroscopic terms. The state comes from the project's Kalman filter (``estimator.*``); its
input-disturbance estimate is not used (the integrators take the disturbance out). Attitude
errors are Euler-angle differences, valid at the moderate tilts the tilt limit keeps (PX4
uses quaternions).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_sim.config.base import Real, Schema, quantity
from quad_mpc.controllers.base import StateFeedbackController
from quad_mpc.heading import wrap
from quad_sim.state import PHI, PSI, THETA

Triple = tuple[Real, Real, Real]


class PidSettings(Schema):
    """Gains and limits of the cascaded PID (x, y, z or roll, pitch, yaw triples)."""

    position_p: Triple = quantity((1.5, 1.5, 2.0), "position P gain", "1/s", min_length=3,
                                  max_length=3)
    velocity_p: Triple = quantity((3.0, 3.0, 5.0), "velocity P gain", "1/s", min_length=3,
                                  max_length=3)
    velocity_i: Triple = quantity((0.5, 0.5, 2.0), "velocity I gain", "1/s^2", min_length=3,
                                  max_length=3)
    velocity_d: Triple = quantity((0.0, 0.0, 0.0), "velocity D gain", "1", min_length=3,
                                  max_length=3)
    velocity_integral_limit: Real = quantity(2.0, "bound on each velocity integrator's "
                                             "contribution", "m/s^2", ge=0.0, le=100.0)
    max_speed_xy: Real = quantity(12.0, "horizontal speed setpoint limit", "m/s", gt=0.0,
                                  le=100.0)
    max_speed_z: Real = quantity(5.0, "vertical speed setpoint limit", "m/s", gt=0.0,
                                 le=100.0)
    max_tilt: Real = quantity(0.5, "tilt limit of the attitude setpoint (the MPC's soft "
                              "tilt limits are +-0.5 rad)", "rad", gt=0.0, le=1.4)
    attitude_p: Triple = quantity((8.0, 8.0, 4.0), "attitude P gain", "1/s", min_length=3,
                                  max_length=3)
    max_rate: Triple = quantity((6.0, 6.0, 3.0), "body-rate setpoint limit", "rad/s",
                                min_length=3, max_length=3)
    rate_p: Triple = quantity((18.0, 18.0, 10.0), "body-rate P gain (on the angular "
                              "acceleration)", "1/s", min_length=3, max_length=3)
    rate_i: Triple = quantity((2.0, 2.0, 1.0), "body-rate I gain", "1/s^2", min_length=3,
                              max_length=3)
    rate_d: Triple = quantity((0.0, 0.0, 0.0), "body-rate D gain", "1", min_length=3,
                              max_length=3)
    rate_integral_limit: Real = quantity(5.0, "bound on each rate integrator's contribution",
                                         "rad/s^2", ge=0.0, le=1000.0)


class CascadedPid(StateFeedbackController):
    """Cascaded PID: position P -> velocity PID -> attitude P -> body-rate PID
    (module docstring).

    Examples
    --------
    >>> from quad_sim.params import VehicleParams
    >>> pid = CascadedPid(VehicleParams(), 0.02, {"position_p": [1.0, 1.0, 1.5]})
    >>> pid.update(0.0, [0.0] * 6, None).result.u.shape
    (4,)
    """

    Settings = PidSettings

    def __init__(self, vehicle: Any, Ts: float, settings: Any = None, **context: Any) -> None:
        super().__init__(vehicle, Ts, settings, **context)
        s = self.settings
        self._gains = {k: np.array(getattr(s, k), dtype=float) for k in (
            "position_p", "velocity_p", "velocity_i", "velocity_d", "attitude_p", "max_rate",
            "rate_p", "rate_i", "rate_d")}
        self._inertia = np.array(vehicle.inertia, dtype=float)
        self._kr = np.array(vehicle.kr, dtype=float)
        self.reset_state()

    def reset_state(self) -> None:
        self._vel_int = np.zeros(3)
        self._rate_int = np.zeros(3)
        self._vel_err_prev: np.ndarray | None = None
        self._rate_err_prev: np.ndarray | None = None
        self._saturated = np.zeros(4, dtype=bool)   # last command at a bound, per input

    def control(self, t: float, x_hat: np.ndarray, d_hat: np.ndarray,
                reference: Any) -> np.ndarray:
        ref = self.target(t, x_hat, reference)
        a_sp = self._velocity_loop(x_hat, ref)
        thrust, att_sp = self._thrust_and_attitude(a_sp, x_hat[3:6], ref["yaw"])
        rate_sp = self._attitude_loop(x_hat, att_sp, ref["yaw_rate"])
        torque = self._rate_loop(x_hat, rate_sp)
        l = self.vehicle.arm_length
        u = np.array([thrust, torque[0] / l, torque[1] / l, torque[2]])
        self._saturated = (u <= self.lower) | (u >= self.upper)
        return u

    def _velocity_loop(self, x: np.ndarray, ref: dict) -> np.ndarray:
        g, s = self._gains, self.settings
        v_sp = ref["velocity"] + g["position_p"] * (ref["position"] - x[0:3])
        speed = math.hypot(v_sp[0], v_sp[1])
        if speed > s.max_speed_xy:
            v_sp[0:2] *= s.max_speed_xy / speed
        v_sp[2] = min(max(v_sp[2], -s.max_speed_z), s.max_speed_z)
        err = v_sp - x[3:6]
        deriv = (np.zeros(3) if self._vel_err_prev is None
                 else (err - self._vel_err_prev) / self.Ts)
        self._vel_err_prev = err
        # Conditional integration: not while the thrust is saturated in the direction of err.
        if not self._saturated[0]:
            self._vel_int = np.clip(self._vel_int + g["velocity_i"] * err * self.Ts,
                                    -s.velocity_integral_limit, s.velocity_integral_limit)
        a_sp = (ref["acceleration"] + g["velocity_p"] * err + self._vel_int
                + g["velocity_d"] * deriv)
        # Tilt limit: the horizontal acceleration the limited tilt can give.
        gz = self.vehicle.gravity - a_sp[2]
        limit = max(gz, 0.1 * self.vehicle.gravity) * math.tan(s.max_tilt)
        horizontal = math.hypot(a_sp[0], a_sp[1])
        if horizontal > limit:
            a_sp[0:2] *= limit / horizontal
        return a_sp

    def _thrust_and_attitude(self, a_sp: np.ndarray, v: np.ndarray,
                             yaw: float) -> tuple[float, np.ndarray]:
        """Total thrust [N] and (phi, theta, psi) setpoint for the acceleration a_sp (NED).

        From m a = -u1 R e_z + m g e_z - kt v: the thrust vector is m (a - g e_z) + kt v
        (the drag feed-forward)."""
        vehicle = self.vehicle
        force = (vehicle.mass * (a_sp - np.array([0.0, 0.0, vehicle.gravity]))
                 + np.asarray(vehicle.kt) * v)
        thrust = float(np.linalg.norm(force))
        zb = -force / thrust if thrust > 1e-9 else np.array([0.0, 0.0, 1.0])
        xc = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        yb = np.cross(zb, xc)
        yb /= np.linalg.norm(yb)
        xb = np.cross(yb, zb)
        # R = [xb yb zb] = Rz(psi) Ry(theta) Rx(phi): ZYX Euler angles.
        phi = math.atan2(yb[2], zb[2])
        theta = -math.asin(max(-1.0, min(1.0, xb[2])))
        return thrust, np.array([phi, theta, yaw])

    def _attitude_loop(self, x: np.ndarray, att_sp: np.ndarray, yaw_rate: float) -> np.ndarray:
        g = self._gains
        err = np.array([att_sp[0] - x[PHI], att_sp[1] - x[THETA], wrap(att_sp[2] - x[PSI])])
        rate_sp = g["attitude_p"] * err + np.array([0.0, 0.0, yaw_rate])
        return np.clip(rate_sp, -g["max_rate"], g["max_rate"])

    def _rate_loop(self, x: np.ndarray, rate_sp: np.ndarray) -> np.ndarray:
        g, s = self._gains, self.settings
        w = x[9:12]
        err = rate_sp - w
        deriv = (np.zeros(3) if self._rate_err_prev is None
                 else (err - self._rate_err_prev) / self.Ts)
        self._rate_err_prev = err
        free = ~self._saturated[1:4]
        self._rate_int = np.where(free, np.clip(self._rate_int + g["rate_i"] * err * self.Ts,
                                                -s.rate_integral_limit,
                                                s.rate_integral_limit), self._rate_int)
        alpha = g["rate_p"] * err + self._rate_int + g["rate_d"] * deriv
        inertia = self._inertia
        # I w' = tau - w x I w - kr w: feed-forward of the gyroscopic and drag torques.
        return inertia * alpha + np.cross(w, inertia * w) + self._kr * w


__all__ = ["CascadedPid", "PidSettings"]
