"""Extended Kalman filter along the LTV MPC's linearizations, with the disturbance states.

The estimator of ``mpc.model`` ``ltv`` and ``nmpc``. State ``[x (12, world, absolute); d
(nd)]`` with the constant-disturbance model of :class:`~quad_mpc.estimator.KalmanEstimator`
(``"input"``: d adds to the commanded input; ``"acceleration"``: d adds to the translational
and rotational accelerations; ``"input_lateral"``: both, the input part and a world-horizontal
acceleration), which keeps the MPC offset-free. Each step, at the current
estimate and the applied input:

    predict   x- = x + e,  [[Ad, Bd, Ed, e]] from expm([[A, B, E, f], 0] Ts)  (the LTV MPC's
              exact ZOH of the affine linearization),  P- = F P F^T + Q,  F = [[Ad, Ed], [0, I]]
    correct   K = P- C^T (C P- C^T + R)^-1,  z = z- + K (y - C x-)  (yaw innovation wrapped),
              P = (I - K C) P- (I - K C)^T + K R K^T  (Joseph form)

The noise settings are the Kalman filter's (:class:`~quad_mpc.estimator.EstimatorConfig`);
the covariance starts at that filter's steady state, and the same detectability check applies.
Verb: ``x_hat = ekf.update(u, y)``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quad_mpc.estimator import (EstimatorConfig, KalmanEstimator, _broadcast, _check_vector,
                                disturbance_noise)
from quad_mpc.heading import wrap_array
from quad_mpc.linearization import LinearModel, disturbance_size, selection_matrix
from quad_mpc.mpc.ltv import expm_stack
from quad_mpc.mpc.symbolic import Linearization, split_disturbance
from quad_sim.errors import ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX, P, PSI, Q, R, VX, VY, VZ


class ExtendedKalmanEstimator:
    """EKF on the nonlinear model (see module docstring); interface of KalmanEstimator.

    Parameters
    ----------
    model : LinearModel
        Hover model: supplies Ts, the measured outputs and the initial covariance.
    config : EstimatorConfig
    params : VehicleParams
        The controller's nominal vehicle.

    Attributes
    ----------
    x_hat : ndarray, shape (12,)
    d_hat : ndarray, shape (nd,)
    disturbance_model : str
    covariance : ndarray, shape (12 + nd, 12 + nd)
        Current a-posteriori covariance.

    Raises
    ------
    ConfigError
        As :class:`KalmanEstimator` (noise sizes, undetectable disturbance model).
    """

    def __init__(self, model: LinearModel, config: EstimatorConfig | None,
                 params: VehicleParams) -> None:
        config = EstimatorConfig() if config is None else config
        steady = KalmanEstimator(model, config)       # the checks, and the initial covariance
        self.model, self.config, self.params = model, config, params
        self.disturbance_model = config.disturbance_model
        nd = disturbance_size(model, config.disturbance_model)
        self._nd, self._ny = nd, len(model.measured)
        self._p0 = np.array(steady.covariance)
        self._q = np.diag(np.concatenate([
            _broadcast("process_noise", config.process_noise, NX),
            disturbance_noise(config, nd)]))
        self._r = np.diag(_broadcast("measurement_noise", config.measurement_noise, self._ny))
        self._c = np.hstack([model.C_meas, np.zeros((self._ny, nd))])
        self._lin = Linearization(params, 1)
        self._yaw_row = model.measured.index(PSI) if PSI in model.measured else None
        self._measured = list(model.measured)
        self._acc_sel = selection_matrix((VX, VY, VZ, P, Q, R)).T
        self.reset(np.array(model.x_op))

    @property
    def x_hat(self) -> np.ndarray:
        """Current state estimate, shape (12,) (a copy)."""
        return self._z[:NX].copy()

    @property
    def d_hat(self) -> np.ndarray:
        """Current disturbance estimate, shape (nd,) (a copy)."""
        return self._z[NX:].copy()

    def reset(self, x0: Sequence[float], d0: Sequence[float] | None = None) -> None:
        """Set the estimate to ``x0`` (12,), ``d0`` (nd,) or zero, and the covariance to the
        steady-state Kalman filter's."""
        x0 = _check_vector("x0", x0, NX)
        d0 = np.zeros(self._nd) if d0 is None else _check_vector("d0", d0, self._nd)
        self._z = np.concatenate([x0, d0])
        self.covariance = self._p0.copy()

    def update(self, u: Sequence[float], y: Sequence[float]) -> np.ndarray:
        """Predict with the applied input ``u`` (4,), correct with ``y`` (ny,); returns x_hat.

        Raises
        ------
        ConfigError
            ``u`` or ``y`` has the wrong size or is not finite (estimate unchanged).
        ModelValidityError
            The step produced a non-finite estimate (estimate unchanged).
        """
        u = _check_vector("u", u, NU)
        y = _check_vector("y", y, self._ny)
        n, nd = NX, self._nd
        x, d = self._z[:n], self._z[n:]
        d_in, d_acc = split_disturbance(d, self.disturbance_model)
        f, a, b = (v[0] for v in self._lin(x[None, :], u[None, :], d_in, d_acc))
        if self.disturbance_model == "input":
            e = b
        elif self.disturbance_model == "acceleration":
            e = self._acc_sel
        elif self.disturbance_model == "input_lateral":
            e = np.hstack([b, self._acc_sel[:, :2]])
        else:
            e = np.zeros((n, 0))
        k = NU + nd + 1
        aug = np.zeros((n + k, n + k))
        aug[:n, :n], aug[:n, n:n + NU], aug[:n, n + NU:n + NU + nd] = a, b, e
        aug[:n, -1] = f
        ex = expm_stack((aug * self.model.Ts)[None])[0]
        big = np.eye(n + nd)
        big[:n, :n], big[:n, n:] = ex[:n, :n], ex[:n, n + NU:n + NU + nd]
        z_pred = self._z.copy()
        z_pred[:n] += ex[:n, -1]
        p_pred = big @ self.covariance @ big.T + self._q
        c = self._c
        innovation = y - z_pred[self._measured]
        if self._yaw_row is not None:
            innovation[self._yaw_row] = wrap_array(innovation[self._yaw_row])
        s = c @ p_pred @ c.T + self._r
        try:
            gain = np.linalg.solve(s, c @ p_pred).T
        except np.linalg.LinAlgError:
            raise ModelValidityError("EKF update: singular innovation covariance (the "
                                     "prediction diverged); estimate left unchanged") from None
        z_new = z_pred + gain @ innovation
        ikc = np.eye(n + nd) - gain @ c
        p_new = ikc @ p_pred @ ikc.T + gain @ self._r @ gain.T
        if not (math.isfinite(z_new.sum()) and math.isfinite(p_new.sum())):
            raise ModelValidityError("EKF update produced a non-finite estimate; estimate "
                                     "left unchanged")
        self._z, self.covariance = z_new, p_new
        return self.x_hat


__all__ = ["ExtendedKalmanEstimator"]
