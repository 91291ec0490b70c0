"""The MPC controller: each step, targets -> QP vectors -> solve -> plan or fallback -> result.

:class:`MpcController` owns the pieces built once (:class:`~quad_mpc.mpc.qp.MpcQp` and its
:class:`~quad_mpc.mpc.solver.QpSolver`, the :class:`~quad_mpc.mpc.targets.Targets`, the
:class:`~quad_mpc.mpc.fallback.FallbackLadder`) and the heading frame (quad_mpc.heading) it
works in. The design, the weights and measured performance are in ``docs/controller.md``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_mpc.heading import HeadingFrame, HeadingReference, wrap
from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig, float_array
from quad_mpc.mpc.cost import CostWeights, rate_augmented_dare
from quad_mpc.mpc.dense import DaqpSolver
from quad_mpc.mpc.disturbance import DisturbanceTerm
from quad_mpc.mpc.fallback import FallbackLadder
from quad_mpc.mpc.qp import MpcQp
from quad_mpc.mpc.result import MpcResult, MpcStatus
from quad_mpc.mpc.solver import QpSolution, QpSolver
from quad_mpc.mpc.targets import StepTargets, Targets
from quad_sim.dynamics import continuous_dynamics
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import NX, PSI, STATE_NAMES

#: Largest |entry| of a state estimate :meth:`MpcController.update` accepts [m, m/s, rad,
#: rad/s]. Far beyond any flight (1e6 km, 1e9 m/s), but it keeps every number of the QP many
#: orders of magnitude below OSQP's data limit; larger states make the linear prediction, and
#: float64 positions at metre resolution, meaningless.
MAX_STATE_MAGNITUDE = 1e9


class MpcController:
    """Linear MPC on OSQP with move blocking, soft state limits, preview and a fallback ladder.

    Parameters
    ----------
    model : LinearModel
        Linearized, discretized model (e.g. :func:`quad_mpc.linearization.hover_model`); its
        operating point must be an equilibrium and ``model.Ts == config.Ts``.
    config : MpcConfig
    params : VehicleParams
        Supplies the input bounds (eqs. 28-30) and the mixer for the motor constraints.

    Raises
    ------
    ConfigError
        Inconsistent model, config and params, or no LQR/terminal cost for these weights.
    SolverError
        OSQP refused the QP.

    Notes
    -----
    Call :meth:`update` once per sample. The controller remembers the last input it returned
    (for the rate penalty), the last good plan (for the fallback) and the solver's iterate
    (for the warm start); :meth:`reset` forgets them.
    """

    def __init__(self, model: LinearModel, config: MpcConfig,
                 params: VehicleParams) -> None:
        _check_setup(model, config, params)
        self.model, self.config, self.params = model, config, params
        self._u_lb, self._u_ub = params.input_bounds()
        self._clip_tol = 1e-3 * (self._u_ub - self._u_lb)   # "clipped" = moved by > 0.1 %
        weights = CostWeights.from_config(config, model)
        gain, terminal = rate_augmented_dare(model, weights)
        self._targets = Targets(model, config)
        self._disturbance = DisturbanceTerm(model)
        self._fallback = FallbackLadder(model, config.N, config.fallback_steps, gain,
                                        self._u_lb, self._u_ub)
        self._qp = MpcQp(model, config, params, weights, terminal)
        # DAQP solves a step from the controller's data (DaqpSolver.solve_step); OSQP from
        # the QP vectors set_step writes.
        self._direct = config.solver == "daqp"
        self._solver = (DaqpSolver(self._qp, config, self._targets) if self._direct
                        else QpSolver(self._qp, config))
        self._forget_input_and_frame()

    def reset(self) -> None:
        """Forget the previous input, plan, warm start and hold point."""
        self._targets.reset()
        self._fallback.reset()
        self._solver.reset()
        self._forget_input_and_frame()

    def _forget_input_and_frame(self) -> None:
        self._u_prev = np.array(self.model.u_op)
        self._frame = HeadingFrame()

    def update_solver_settings(self, **settings: Any) -> None:
        """Change OSQP settings at run time (e.g. ``max_iter``, ``time_limit``).

        Raises
        ------
        ConfigError
            Unknown setting or a time limit not below Ts.
        """
        self._solver.update_settings(**settings)

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only, not by the wall-clock ``time_limit``.

        A wall-clock limit makes the result depend on machine load, so lockstep and
        in-process runs (which must agree bit for bit) use this; real-time control keeps the
        configured ``time_limit``.
        """
        self._solver.set_deterministic(on)

    def update(self, t: float, x_hat: np.ndarray, reference: Any,
               disturbance: np.ndarray | None = None,
               disturbance_model: str = "none") -> MpcResult:
        """One MPC step.

        Parameters
        ----------
        t : float
            Current time t_k [s]; the reference is previewed at t_k + i Ts, i = 1..N.
        x_hat : ndarray, shape (12,)
            State estimate at t_k (absolute, NED/FRD, SI).
        reference : object with ``sample_many(times) -> TrajectorySamples``, or None
            None holds hover at the position and yaw of the first step without a reference.
        disturbance : ndarray, shape (nd,), optional
            Disturbance estimate (e.g. ``estimator.d_hat``).
        disturbance_model : {"none", "input", "acceleration", "input_lateral"}
            How ``disturbance`` enters the prediction model.

        Returns
        -------
        MpcResult

        Raises
        ------
        ConfigError
            Non-numeric, non-finite or wrong-size x_hat, disturbance or reference samples,
            or an x_hat entry beyond +-MAX_STATE_MAGNITUDE. Reference or disturbance values
            that push the QP data past OSQP's range are not an error: that step is a failed
            solve (shifted plan / LQR fallback).
        """
        t, x_world = _checked_time_and_state(t, x_hat)
        # From here on x_hat, the reference, the disturbance and the plan are in the heading
        # frame; results go back to world coordinates.
        frame = self._follow_heading(x_world)
        x_hat = x_world if frame.identity else frame.states_in(x_world)
        if reference is not None and not frame.identity:
            reference = HeadingReference(reference, frame)
        w = self._disturbance.in_frame(disturbance, disturbance_model, frame)
        # Deviation coordinates are taken about the operating point moved to the current
        # position (exact: the dynamics do not depend on position). The QP's variables thus
        # stay small wherever the vehicle is, and so do OSQP's relative tolerances.
        origin = np.array(self.model.x_op)
        origin[0:3] = x_hat[0:3]
        direct = self._direct
        r_dev, vel, acc = self._targets.preview(t, x_hat, reference, origin, frame,
                                                self._solver.r_out if direct else None)
        dx0 = x_hat - origin
        dx0[PSI] = wrap(dx0[PSI])
        du_prev = self._u_prev - self.model.u_op
        if direct:
            solution = self._solver.solve_step(dx0, w, du_prev, r_dev, vel, acc, origin)
            if solution is not None and solution.z is not None:
                return self._apply_plan(x_world, dx0, origin, solution, 0.0, reference is None)
            r_dev = r_dev.copy()          # (the solver's buffer)
            if solution is not None:
                return self._fall_back(x_world, dx0, du_prev,
                                       self._targets.steady(r_dev, vel, acc, w), w, origin,
                                       solution)
        targets = self._targets.steady(r_dev, vel, acc, w)

        const = self._qp.set_step(r_dev, vel, targets, dx0, du_prev, w, origin)
        if not self._solver.load():
            return self._fall_back(x_world, dx0, du_prev, targets, w, origin, QpSolution(
                None, False, "not solved: QP data beyond OSQP's range"))
        if not self._solver.warm_start_shifted(origin) and self.config.M == self.config.N:
            # No previous solution: start the primal from the LQR roll-out, a much better
            # guess than zero after a reference jump (fewer iterations on the first step);
            # with move blocking the LQR moves are a poor plan, so zero is kept there.
            states, inputs, _ = self._fallback.lqr_rollout(dx0, du_prev, targets.xi_first,
                                                           w, origin)
            self._solver.warm_start(self._qp.primal(states, inputs, origin))
        solution = self._solver.solve(origin)
        if solution.z is None:
            return self._fall_back(x_world, dx0, du_prev, targets, w, origin, solution)
        return self._apply_plan(x_world, dx0, origin, solution, const, reference is None)

    def _follow_heading(self, x_world: np.ndarray) -> HeadingFrame:
        """The heading frame for this step (re-centred on the yaw when it moved too far)."""
        frame = self._frame.followed(x_world[PSI] - self.model.x_op[PSI],
                                     self.config.yaw_frame_threshold)
        if frame is not self._frame:
            self._frame = frame
            self._solver.forget()          # the warm start was in the previous frame
        return frame

    def _apply_plan(self, x_world: np.ndarray, dx0: np.ndarray, origin: np.ndarray,
                    solution: QpSolution, const: float, no_reference: bool) -> MpcResult:
        """The solved plan's first input; the plan is kept for the fallback."""
        states, inputs = self._qp.plan(solution.z, dx0, origin)
        if not self._frame.identity:               # the plan is kept in world coordinates
            states = self._frame.states_out(states)
        states[0] = x_world
        if no_reference:
            status = MpcStatus.NO_REFERENCE
        elif solution.accurate:
            status = MpcStatus.OK
        else:
            status = MpcStatus.INACCURATE
        cost = solution.objective + const      # objective = z^T H z + q^T z
        self._fallback.remember(states, inputs)
        return self._result(inputs[0], status, solution, cost, False, states, inputs,
                            self._qp.max_slack(solution.z))

    def _fall_back(self, x_world: np.ndarray, dx0: np.ndarray, du_prev: np.ndarray,
                   targets: StepTargets, w: np.ndarray, origin: np.ndarray,
                   solution: QpSolution) -> MpcResult:
        """After a failed (or skipped) solve: the next rung of the fallback ladder.

        ``x_world`` is in world coordinates; ``dx0``, ``w`` and ``origin`` in the heading frame.
        """
        status, states, inputs, u_cmd = self._fallback.step(
            x_world, dx0, du_prev, targets.xi_first, w, origin, self._frame)
        if self._solver.solution is None:
            # Do not let a diverged iterate seed the next solve.
            self._solver.cold_start()
        return self._result(u_cmd, status, solution, math.nan, True, states, inputs, math.nan)

    def _result(self, u_cmd: np.ndarray, status: MpcStatus, solution: QpSolution,
                cost: float, fallback: bool, states: np.ndarray, inputs: np.ndarray,
                soft: float) -> MpcResult:
        """Clip ``u_cmd`` to the input bounds, remember it and pack the result."""
        u_out = np.minimum(np.maximum(u_cmd, self._u_lb), self._u_ub)
        change = np.abs(u_out - u_cmd)
        clip_amount = float(change.max())
        clipped = bool((change > self._clip_tol).any())
        self._u_prev = u_out
        return MpcResult(u=u_out, status=status, solver_status=solution.status,
                         iterations=solution.iterations, solve_time=solution.run_time,
                         cost=cost, fallback=fallback, clipped=clipped,
                         predicted_states=states, predicted_inputs=inputs,
                         clip_amount=clip_amount, soft_violation=soft)

    @property
    def lqr_gain(self) -> np.ndarray:
        """Gain K (4, 16) of the fallback LQR: ``du = -K ([dx; du_prev] - [x_s; u_s])``."""
        return self._fallback.gain.copy()

    @property
    def qp_size(self) -> tuple[int, int, int]:
        """(variables, constraints, nonzeros of A) of the QP."""
        return self._qp.size


def _check_setup(model: LinearModel, config: MpcConfig, params: VehicleParams) -> None:
    """Raise ConfigError unless model, config and params fit together."""
    if not isinstance(model, LinearModel):
        raise ConfigError(f"model must be a LinearModel, got {type(model).__name__}")
    if not isinstance(config, MpcConfig):
        raise ConfigError(f"config must be an MpcConfig, got {type(config).__name__}")
    if abs(model.Ts - config.Ts) > 1e-12 * config.Ts:
        raise ConfigError(f"model Ts = {model.Ts} s differs from config Ts = {config.Ts} s")
    ny = len(model.tracked)
    if len(config.output_weights) != ny:
        raise ConfigError(f"output_weights has {len(config.output_weights)} entries but the "
                          f"model tracks {ny} outputs "
                          f"{[STATE_NAMES[i] for i in model.tracked]}")
    drift = continuous_dynamics(model.x_op, model.u_op, params)
    if np.abs(drift).max() > 1e-9:
        raise ConfigError(f"the model's operating point is not an equilibrium "
                          f"(f(x_op, u_op) = {drift}); linearize at hover")


def _checked_time_and_state(t: Any, x_hat: Any) -> tuple[float, np.ndarray]:
    """``t`` as a float and ``x_hat`` as a float array (12,), or ConfigError."""
    try:
        t = float(t)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"t must be a number [s], got {t!r}") from None
    x_hat = float_array("x_hat", x_hat)
    if x_hat.shape != (NX,) or not math.isfinite(x_hat.sum()) or not math.isfinite(t):
        raise ConfigError(f"x_hat must be finite with shape ({NX},) and t finite; got "
                          f"shape {x_hat.shape}, t = {t}")
    if not np.abs(x_hat).max() <= MAX_STATE_MAGNITUDE:
        raise ConfigError(f"x_hat entries must be within +-{MAX_STATE_MAGNITUDE:g} (SI "
                          f"units); got {x_hat} (a state the linear MPC cannot handle)")
    return t, x_hat


__all__ = ["MAX_STATE_MAGNITUDE", "MpcController"]
