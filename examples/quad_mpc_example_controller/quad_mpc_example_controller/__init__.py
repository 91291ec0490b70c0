"""An example quad_mpc controller plugin: a PD law from position error to tilt.

Installed, it is the controller ``example_pd``:

    mpc_node --ros-args -p controller:=example_pd -p example_pd.position_gain:=1.5

or ``controller: {name: example_pd, settings: {position_gain: 1.5}}`` in a scenario file.
"""

from __future__ import annotations

import math

import numpy as np

from quad_mpc.controllers import Real, Schema, StateFeedbackController, quantity


class ExamplePdSettings(Schema):
    """Gains of the example PD controller."""

    position_gain: Real = quantity(1.0, "acceleration per metre of position error", "1/s^2",
                                   gt=0.0, le=20.0)
    velocity_gain: Real = quantity(1.8, "acceleration per m/s of velocity error", "1/s",
                                   gt=0.0, le=20.0)
    attitude_gain: Real = quantity(60.0, "angular acceleration per rad of attitude error",
                                   "1/s^2", gt=0.0, le=1000.0)
    rate_gain: Real = quantity(14.0, "angular acceleration per rad/s of rate error", "1/s",
                               gt=0.0, le=1000.0)
    max_tilt: Real = quantity(0.4, "roll and pitch limit", "rad", gt=0.0, le=1.0)


class ExamplePd(StateFeedbackController):
    """PD from position error to a tilt, PD from attitude error to torque (small angles)."""

    Settings = ExamplePdSettings

    def control(self, t, x_hat, d_hat, reference):
        s, v = self.settings, self.vehicle
        ref = self.target(t, x_hat, reference)
        # Desired acceleration (NED), then the thrust and tilt that give it at small angles.
        acc = (ref["acceleration"] + s.position_gain * (ref["position"] - x_hat[0:3])
               + s.velocity_gain * (ref["velocity"] - x_hat[3:6]))
        psi = x_hat[8]
        c, sn = math.cos(psi), math.sin(psi)
        ax, ay = c * acc[0] + sn * acc[1], -sn * acc[0] + c * acc[1]   # heading frame
        g = v.gravity
        theta_ref = float(np.clip(-ax / g, -s.max_tilt, s.max_tilt))
        phi_ref = float(np.clip(ay / g, -s.max_tilt, s.max_tilt))
        thrust = v.mass * (g - acc[2]) / (math.cos(x_hat[6]) * math.cos(x_hat[7]))
        yaw_err = math.remainder(ref["yaw"] - psi, 2 * math.pi)
        att_err = np.array([phi_ref - x_hat[6], theta_ref - x_hat[7], yaw_err])
        rate_err = np.array([0.0, 0.0, ref["yaw_rate"]]) - x_hat[9:12]
        torque = np.array(v.inertia) * (s.attitude_gain * att_err + s.rate_gain * rate_err)
        torque += np.array(v.kr) * x_hat[9:12]          # rotational drag feed-forward
        return np.array([thrust, torque[0] / v.arm_length, torque[1] / v.arm_length,
                         torque[2]])
