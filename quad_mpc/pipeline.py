"""The controller pipeline: Kalman estimator + MPC, one step per measurement.

``mpc_node`` holds exactly one :class:`ControlPipeline`, and the in-process closed loop
(:mod:`quad_mpc.closed_loop`) uses the same class, so both paths compute the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from quad_mpc.estimator import EstimatorConfig, KalmanEstimator, PassThroughEstimator
from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcResult
from quad_mpc.mpc.models import make_controller, uses_ekf
from quad_sim.dynamics import hover_input
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import NX

ESTIMATOR_MODES = ("kalman", "passthrough")

#: Largest accepted measurement magnitude (m, rad, ...): far beyond any valid flight state, far
#: below float overflow.
MEASUREMENT_LIMIT = 1.0e6


@dataclass(frozen=True)
class StepOutput:
    """One pipeline step: the MPC result and the estimate it was computed from."""

    result: MpcResult
    x_hat: np.ndarray          # (12,) state estimate at t_k
    d_hat: np.ndarray          # (nd,) disturbance estimate
    disturbance_model: str


class ControlPipeline:
    """Estimator + MPC on the nominal vehicle; ``mpc.model`` selects the MPC
    (:mod:`quad_mpc.mpc.models`) and with it the estimator (Kalman filter on the hover model,
    or the EKF for ``ltv`` and ``nmpc``).

    Parameters
    ----------
    vehicle : VehicleParams
        The controller's nominal model of the vehicle.
    mpc : MpcConfig
    estimator : EstimatorConfig
    measured : sequence of int
        State indices in each measurement (``"passthrough"`` needs all 12).
    mode : {"kalman", "passthrough"}
        ``passthrough`` uses the measured full state directly (comparison baseline).
    deterministic : bool
        Bound solves by ``max_iter`` only (no wall-clock ``time_limit``): lockstep runs.
    law : object, optional
        The controller stepped on the estimate instead of the MPC ``mpc.model`` names (the
        Kalman filter then estimates; ``mpc`` supplies only Ts): ``update(t, x_hat,
        reference, d_hat, disturbance_model) -> MpcResult``, ``reset()`` and
        ``set_deterministic(on)`` (:class:`quad_mpc.controllers.StateFeedbackController`).

    Notes
    -----
    The estimator starts from the first measurement: measured components as measured, the rest
    zero (at rest), so no initial state has to be configured on the controller side.
    """

    def __init__(self, vehicle: VehicleParams, mpc: MpcConfig, estimator: EstimatorConfig,
                 measured: Sequence[int] = (0, 1, 2, 6, 7, 8), mode: str = "kalman",
                 deterministic: bool = False, law: Any = None) -> None:
        if mode not in ESTIMATOR_MODES:
            raise ConfigError(f"estimator mode must be one of {ESTIMATOR_MODES}, got {mode!r}")
        measured = tuple(int(i) for i in measured)
        if mode == "passthrough" and measured != tuple(range(NX)):
            raise ConfigError("passthrough estimation needs the full state measured "
                              f"(indices 0..11), got {measured}")
        self.vehicle, self.mpc_config, self.estimator_config = vehicle, mpc, estimator
        self.measured = measured
        self.mode = mode
        self.model = hover_model(vehicle, mpc.Ts, measured=measured if mode == "kalman"
                                 else (0, 1, 2, 6, 7, 8))
        self.controller = make_controller(self.model, mpc, vehicle) if law is None else law
        if mode != "kalman":
            self.estimator = PassThroughEstimator(self.model)
        elif law is None and uses_ekf(mpc):
            from quad_mpc.ekf import ExtendedKalmanEstimator

            self.estimator = ExtendedKalmanEstimator(self.model, estimator, vehicle)
        else:
            self.estimator = KalmanEstimator(self.model, estimator)
        # Lockstep / in-process: no wall-clock time limit, so results do not depend on load.
        self.controller.set_deterministic(deterministic)
        self.hover = hover_input(vehicle)
        self.reset()

    @property
    def disturbance_model(self) -> str:
        return getattr(self.estimator, "disturbance_model", "none")

    def reset(self) -> None:
        """Forget the estimate and the plan (next measurement re-initializes)."""
        self.initialized = False
        self.u_prev = self.hover.copy()
        self.controller.reset()

    def step(self, t: float, y: Sequence[float], reference: Any) -> StepOutput:
        """Estimate from measurement ``y`` taken at ``t`` and solve the MPC.

        Parameters
        ----------
        t : float
            Time of the measurement [s] (the control instant t_k).
        y : array_like, shape (len(measured),)
        reference : trajectory with ``sample_many`` or None (hover at the current position)

        Raises
        ------
        ConfigError
            Malformed or non-finite y (the pipeline's state is left unchanged).
        """
        try:
            y = np.asarray(y, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"measurement must be {len(self.measured)} numbers, got "
                              f"{type(y).__name__}") from None
        # One reduction for the usual case (finite, not absurd: NaN fails the <= too).
        if y.shape == (len(self.measured),) and np.abs(y).max() <= MEASUREMENT_LIMIT:
            pass
        elif y.shape != (len(self.measured),) or not np.isfinite(y).all():
            raise ConfigError(f"measurement must be {len(self.measured)} finite values, got "
                              f"shape {y.shape}")
        elif (np.abs(y) > MEASUREMENT_LIMIT).any():
            # Finite but absurd (e.g. 1e308): refuse before the estimator takes it, or the
            # estimate would overflow and disable the controller for good.
            raise ConfigError(f"measurement has absurd values (|y| > {MEASUREMENT_LIMIT:g}): "
                              f"{y.tolist()}")
        snapshot = self._snapshot()
        if not self.initialized:
            x0 = np.zeros(NX)
            x0[list(self.measured)] = y
            self.estimator.reset(x0)
            x_hat = x0
            self.initialized = True
        else:
            x_hat = self.estimator.update(self.u_prev, y)
        d_hat = np.asarray(self.estimator.d_hat, dtype=float)
        try:
            result = self.controller.update(t, x_hat, reference, d_hat, self.disturbance_model)
        except Exception:
            self._restore(snapshot)   # a refused step leaves the pipeline as it was
            raise
        self.u_prev = np.asarray(result.u, dtype=float)
        return StepOutput(result, np.array(x_hat, dtype=float), d_hat, self.disturbance_model)

    def _snapshot(self):
        est = self.estimator
        if type(est) is KalmanEstimator:
            # Its update and reset replace (never modify) the arrays they change.
            return self.initialized, self.u_prev, dict(vars(est))
        # Read-only arrays (the filter's constant matrices) cannot change: not copied.
        state = {k: (v.copy() if isinstance(v, np.ndarray) and v.flags.writeable else v)
                 for k, v in vars(est).items()}
        return self.initialized, self.u_prev.copy(), state

    def _restore(self, snapshot) -> None:
        self.initialized, self.u_prev, state = snapshot
        vars(self.estimator).update(state)

    def applied(self, u: Sequence[float]) -> None:
        """Tell the estimator that ``u`` (e.g. a safe fallback command) was applied instead."""
        self.u_prev = np.asarray(u, dtype=float)
