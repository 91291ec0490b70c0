"""What the LTV and the nonlinear MPC share: full-state targets along the reference, the cost,
the fallback ladder and the result.

Both controllers work in world coordinates with the origin of the positions moved to the
current position each step (the dynamics do not depend on position), on the absolute states
and inputs; they need no heading frame, since they linearize (or integrate) at the actual yaw.
Their cost is the hover MPC's (:mod:`quad_mpc.mpc.qp`) with the targets taken along the
reference instead of from the hover model::

    J = sum_{i=1..N}   |Wy (C x_i - r_i)|^2 + |Wv (vel_i - vel_ref_i)|^2
      + sum_{i=0..N-1} |Wu (u_i - u_ref_i)|^2 + |Wdu (u_i - u_{i-1})|^2
      + [xi_N - xi_ref]^T P_T [xi_N - xi_ref] + rho sum(s)

where the full-state targets (attitude and body rates) and ``u_ref_i`` (thrust and torques)
follow from the reference by differential flatness (:class:`TrackingTargets`), ``P_T`` is the hover
model's DARE terminal weight turned to the reference's final yaw, and the slacks ``s`` soften
the configured state limits. At hover, with the linearization at hover, this is exactly the
hover MPC's QP (``test/core/mpc/test_ltv.py`` checks the first moves agree).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_mpc.heading import HeadingFrame, wrap
from quad_mpc.linearization import LinearModel, mixer_inverse_matrix
from quad_mpc.mpc.config import MpcConfig, float_array
from quad_mpc.mpc.cost import CostWeights, rate_augmented_dare
from quad_mpc.mpc.disturbance import DisturbanceTerm
from quad_mpc.mpc.fallback import FallbackLadder
from quad_mpc.mpc.result import MpcResult, MpcStatus
from quad_mpc.mpc.targets import govern_distance, govern_yaw
from quad_mpc.mpc.symbolic import split_disturbance
from quad_sim.dynamics import mixer
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX, PHI, PSI, STATE_NAMES, THETA

#: Largest |phi|, |theta| [rad] of a point the LTV MPC linearizes at (the Euler angles are
#: singular at pi/2; a plan that leans further is linearized at this tilt).
MAX_LINEARIZATION_TILT = 1.3
#: Rotors of a linearization point are kept inside this fraction of [0, omega_max^2], where
#: the motor saturation is inactive and the model differentiable.
ROTOR_MARGIN = 0.01
#: Largest |entry| of a state estimate the controllers accept (as the hover MPC's).
MAX_STATE_MAGNITUDE = 1e9


def yaw_turn(yaw: float) -> np.ndarray:
    """T (16, 16) with ``xi_world = T xi_heading``: turns (x, y) and (vx, vy) by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(NX + NU)
    for i, j in ((0, 1), (3, 4)):
        t[i, i], t[i, j], t[j, i], t[j, j] = c, -s, s, c
    return t


class TrackingTargets:
    """Reference preview and the full-state and input targets along it (differential
    flatness of the quadrotor).

    The reference is sampled at t + k Ts, k = 0..N+1. At each sample the thrust vector
    ``-u1 R e3 = m (a - g e3 - d_acc) + kt v`` and the yaw give thrust, roll and pitch; their
    central differences over the grid give the Euler rates, hence the body rates (p, q, r),
    and the differences of those give the torques that fly the reference (Euler's equation
    with the drag and gyroscopic terms). Without the rates and torques the targets of a
    circle hold the attitude still while it has to rotate: the terminal cost and the input
    weights then pull against the reference, a lag that grows with omega^2 (measured on the
    2 m circle: 0.30 m at 3 rad/s with hover rates, see docs/controller.md).

    Parameters
    ----------
    config : MpcConfig
    params : VehicleParams
    """

    def __init__(self, config: MpcConfig, params: VehicleParams) -> None:
        self.config, self.params = config, params
        self._grid = config.Ts * np.arange(0, config.N + 2)
        self._minv = mixer_inverse_matrix(params)
        self.reset()

    def reset(self) -> None:
        """Forget the hold point."""
        self._hold: np.ndarray | None = None

    def preview(self, t: float, x_hat: np.ndarray, reference: Any, disturbance: np.ndarray,
                kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Full-state and input targets along the reference.

        Parameters
        ----------
        t : float
            Current time [s].
        x_hat : ndarray, shape (12,)
            State estimate (world, absolute).
        reference : object with ``sample_many(times)``, or None (hold the first position and
            yaw without a reference)
        disturbance : ndarray, shape (nd,)
        kind : {"none", "input", "acceleration", "input_lateral"}

        Returns
        -------
        x_ref : ndarray, shape (N, 12)
            Targets of x_1..x_N at t + i Ts (absolute world; yaw unwrapped around the current
            yaw; body rates from the attitude's motion).
        u_ref : ndarray, shape (N, 4)
            Targets of u_0..u_{N-1}: the input held over [t + i Ts, t + (i+1) Ts] that flies
            the reference (thrust averaged over the interval, torques from the change of the
            body rates over it).
        """
        cfg, prm, N = self.config, self.params, self.config.N
        n = N + 2
        if reference is None:
            if self._hold is None:
                self._hold = np.array(x_hat)
            pos = np.broadcast_to(self._hold[0:3], (n, 3))
            vel = acc = np.zeros((n, 3))
            yaw = np.full(n, self._hold[PSI])
        else:
            self._hold = None
            s = reference.sample_many(t + self._grid)
            pos, vel, acc, yaw = (float_array(f"reference {k} samples", getattr(s, k))
                                  for k in ("position", "velocity", "acceleration", "yaw"))
            if (pos.shape != (n, 3) or vel.shape != (n, 3) or acc.shape != (n, 3)
                    or yaw.shape != (n,)):
                raise ConfigError(f"reference.sample_many returned shapes {pos.shape}, "
                                  f"{vel.shape}, {acc.shape}, {yaw.shape}; expected ({n}, 3)"
                                  f" for position, velocity, acceleration and ({n},) for yaw")
            if not math.isfinite(pos.sum() + vel.sum() + acc.sum() + yaw.sum()):
                raise ConfigError("reference samples must be finite")
        if cfg.max_reference_distance > 0.0:
            pos = govern_distance(pos, x_hat[0:3], cfg.max_reference_distance)
        yaw = x_hat[PSI] + govern_yaw(yaw, x_hat[PSI], cfg.max_yaw_error)
        d_in, d_acc = split_disturbance(disturbance, kind)
        # Thrust vector: -u1 R e3 = m (a - g e3 - d_acc) + kt v (NED, world).
        force = prm.mass * (acc - d_acc[0:3]) + np.asarray(prm.kt) * vel
        force[:, 2] -= prm.mass * prm.gravity
        thrust = np.sqrt(np.einsum("ij,ij->i", force, force))
        b = -force / np.maximum(thrust, 1e-9)[:, None]           # R e3, world
        c, s_ = np.cos(yaw), np.sin(yaw)
        bx, by = c * b[:, 0] + s_ * b[:, 1], -s_ * b[:, 0] + c * b[:, 1]   # turned by -yaw
        states = np.zeros((n, NX))
        states[:, 0:3], states[:, 3:6] = pos, vel
        phi = states[:, PHI] = -np.arcsin(np.minimum(np.maximum(by, -1.0), 1.0))
        theta = states[:, THETA] = np.arctan2(bx, b[:, 2])
        states[:, PSI] = yaw
        # Body rates from the Euler rates (inverse ZYX kinematics); the Euler rates by central
        # differences (one-sided at the ends, which no target uses; np.gradient's formulas,
        # without its 20 us of overhead per call).
        ts = cfg.Ts
        euler = states[:, 6:9]
        de = np.empty_like(euler)
        de[1:-1] = (euler[2:] - euler[:-2]) / (2.0 * ts)
        de[0], de[-1] = (euler[1] - euler[0]) / ts, (euler[-1] - euler[-2]) / ts
        dphi, dth, dpsi = de.T
        sphi, cphi, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        rates = states[:, 9:12]
        rates[:, 0] = dphi - dpsi * sth
        rates[:, 1] = dth * cphi + dpsi * cth * sphi
        rates[:, 2] = -dth * sphi + dpsi * cth * cphi
        # Inputs held over each interval: torques from the rate change across it (exact for
        # the discrete step), thrust and rates at its midpoint.
        w_mid = 0.5 * (rates[:-2] + rates[1:-1])
        w_dot = (rates[1:-1] - rates[:-2]) / ts
        u_ref = np.zeros((N, NU))
        u_ref[:, 0] = 0.5 * (thrust[:-2] + thrust[1:-1])
        ix, iy, iz = prm.inertia
        kr, arm = prm.kr, prm.arm_length
        p, q, r = w_mid.T
        tau = np.empty((N, 3))
        tau[:, 0] = (ix * (w_dot[:, 0] - d_acc[3]) - (iy - iz) * q * r + kr[0] * p) / arm
        tau[:, 1] = (iy * (w_dot[:, 1] - d_acc[4]) - (iz - ix) * p * r + kr[1] * q) / arm
        tau[:, 2] = iz * (w_dot[:, 2] - d_acc[5]) - (ix - iy) * p * q + kr[2] * r
        u_ref[:, 1:] = tau
        if prm.rotor_inertia:
            # The gyroscopic moment of the rotors spinning at this input (one fixed-point
            # pass: it changes the torques by < 1e-3 of themselves).
            w_r = np.sqrt(np.maximum(u_ref @ self._minv.T, 0.0)) @ np.array([-1., 1., -1., 1.])
            u_ref[:, 1] += prm.rotor_inertia * q * w_r / arm
            u_ref[:, 2] -= prm.rotor_inertia * p * w_r / arm
        u_ref -= d_in
        return states[1:-1], u_ref


class TrackingController:
    """Base of :class:`~quad_mpc.mpc.ltv.LtvController` and
    :class:`~quad_mpc.mpc.nmpc.NmpcController`: checks, targets, cost weights, fallback.

    Parameters
    ----------
    model : LinearModel
        The hover model (supplies the terminal weight, the LQR fallback and the disturbance
        maps); ``model.Ts == config.Ts``, tracked outputs (x, y, z, psi).
    config : MpcConfig
    params : VehicleParams

    Notes
    -----
    Subclasses implement ``_solve(x0, x_ref, u_ref, xi_ref, p_term, d_in, d_acc, guess_x,
    guess_u)`` (positions relative to the current one; ``guess_*`` from :meth:`guess`)
    returning ``(states (N+1, 12), inputs (N, 4), info)`` or ``(None, None, info)`` with
    ``info = (solver_status, iterations, solve_time, cost, accurate, soft_violation)``.
    """

    def __init__(self, model: LinearModel, config: MpcConfig, params: VehicleParams) -> None:
        if not isinstance(config, MpcConfig):
            raise ConfigError(f"config must be an MpcConfig, got {type(config).__name__}")
        if abs(model.Ts - config.Ts) > 1e-12 * config.Ts:
            raise ConfigError(f"model Ts = {model.Ts} s differs from config Ts = {config.Ts} s")
        if tuple(model.tracked) != (0, 1, 2, PSI) or len(config.output_weights) != 4:
            raise ConfigError(f"mpc.model {config.model!r} tracks x, y, z, psi: output_weights "
                              f"needs 4 entries, got {len(config.output_weights)}")
        if config.M != config.N:
            raise ConfigError(f"mpc.model {config.model!r} plans every move: it needs "
                              f"M == N, got M = {config.M}, N = {config.N}")
        self.model, self.config, self.params = model, config, params
        self.weights = CostWeights.from_config(config, model)
        gain, terminal = rate_augmented_dare(model, self.weights)
        self._terminal = terminal if config.terminal_cost else np.zeros_like(terminal)
        self._u_lb, self._u_ub = params.input_bounds()
        self._clip_tol = 1e-3 * (self._u_ub - self._u_lb)
        self._fallback = FallbackLadder(model, config.N, config.fallback_steps, gain,
                                        self._u_lb, self._u_ub)
        self._disturbance = DisturbanceTerm(model)
        self._targets = TrackingTargets(config, params)
        self._minv = mixer_inverse_matrix(params)
        self._mix = np.column_stack([mixer(e, params) for e in np.eye(NU)])
        self.motor_matrix = self._minv / params.omega_max ** 2
        self.soft = [(STATE_NAMES.index(n), lo, hi) for n, lo, hi in config.soft_limits]
        self.reset()

    def reset(self) -> None:
        """Forget the previous input, plan and warm start."""
        self._targets.reset()
        self._fallback.reset()
        self._u_prev = np.array(self.model.u_op)
        self._plan: tuple[np.ndarray, np.ndarray] | None = None   # world states, inputs
        self._forget()

    def _forget(self) -> None:
        """Subclasses: drop the solver's warm start."""

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by iterations only (lockstep runs); subclasses override."""

    def terminal_weight(self, yaw: float) -> np.ndarray:
        """P_T (16, 16) turned to ``yaw`` (the hover model's is for yaw 0)."""
        t = yaw_turn(yaw)
        return t @ self._terminal @ t.T

    def guess(self, x_hat: np.ndarray, x_ref: np.ndarray | None = None,
              u_ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Warm start / linearization trajectory (world): the last plan shifted one step, or
        (first step, after a fallback) the targets ``x_ref``, ``u_ref`` (absolute world), or
        hover at ``x_hat`` without them. States (N+1, 12) start at x_hat; inputs (N, 4)."""
        N = self.config.N
        if self._plan is None:
            if x_ref is not None and u_ref is not None:
                states = np.vstack([x_hat[None, :], x_ref])
                inputs = np.array(u_ref)
            else:
                states = np.repeat(x_hat[None, :], N + 1, axis=0)
                states[:, 3:] = 0.0
                inputs = np.repeat(self.model.u_op[None, :], N, axis=0)
            states[:, PSI] = x_hat[PSI]
            states[0] = x_hat
            return states, inputs
        ps, pu = self._plan
        states = np.vstack([ps[1:], ps[-1:]])
        inputs = np.vstack([pu[1:], pu[-1:]])
        states[0] = x_hat
        # The plan is linearized at the current yaw all along (a tilted vehicle's thrust
        # direction depends on the yaw to first order, so the planned yaw's excursions steer
        # the translation). Measured on the envelope: the same errors as at the planned yaw
        # (within 2 mm at 2.5 and 3 rad/s), and the yaw-free linearization is the simpler
        # one to reason about.
        states[:, PSI] = x_hat[PSI]
        return states, inputs

    def linearizable(self, states: np.ndarray, inputs: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """States with the tilt clipped to :data:`MAX_LINEARIZATION_TILT` and inputs whose
        rotors are strictly inside their limits (see :data:`ROTOR_MARGIN`)."""
        states = np.array(states)
        tilt = states[:, 6:8]
        np.minimum(np.maximum(tilt, -MAX_LINEARIZATION_TILT, out=tilt),
                   MAX_LINEARIZATION_TILT, out=tilt)
        w2 = self.params.omega_max ** 2
        rotors = np.minimum(np.maximum(inputs @ self._minv.T, ROTOR_MARGIN * w2),
                            (1.0 - ROTOR_MARGIN) * w2)
        return states, rotors @ self._mix.T

    def update(self, t: float, x_hat: np.ndarray, reference: Any,
               disturbance: np.ndarray | None = None,
               disturbance_model: str = "none") -> MpcResult:
        """One MPC step (same contract as :meth:`quad_mpc.mpc.MpcController.update`)."""
        try:
            t = float(t)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"t must be a number [s], got {t!r}") from None
        x_hat = float_array("x_hat", x_hat)
        if (x_hat.shape != (NX,) or not math.isfinite(x_hat.sum()) or not math.isfinite(t)
                or not np.abs(x_hat).max() <= MAX_STATE_MAGNITUDE):
            raise ConfigError(f"x_hat must be finite with shape ({NX},), entries within "
                              f"+-{MAX_STATE_MAGNITUDE:g}, and t finite; got shape "
                              f"{x_hat.shape}, t = {t}")
        # Validates the disturbance (size, model) exactly as the hover MPC does.
        self._disturbance(disturbance, disturbance_model)
        d = np.zeros(0) if disturbance is None else np.asarray(disturbance, dtype=float)
        x_ref, u_ref = self._targets.preview(t, x_hat, reference, d, disturbance_model)
        origin = x_hat[0:3].copy()
        self._origin = origin        # soft limits on positions are shifted by it
        x0 = x_hat.copy()
        x0[0:3] = 0.0
        guess_x, guess_u = self.guess(x_hat, x_ref, u_ref)
        guess_x[:, 0:3] -= origin
        x_ref[:, 0:3] -= origin
        xi_ref = np.concatenate([x_ref[-1], u_ref[-1]])
        d_in, d_acc = split_disturbance(d, disturbance_model)
        states, inputs, info = self._solve(x0, x_ref, u_ref, xi_ref,
                                           self.terminal_weight(x_ref[-1, PSI]), d_in, d_acc,
                                           guess_x, guess_u)
        status_text, iterations, solve_time, cost, accurate, soft = info
        if states is None:
            return self._fall_back(x_hat, x_ref, u_ref, d, disturbance_model, origin, info)
        states = np.array(states)
        states[:, 0:3] += origin
        states[0] = x_hat
        self._plan = (states, inputs)
        self._fallback.remember(states, inputs)
        status = (MpcStatus.NO_REFERENCE if reference is None else
                  MpcStatus.OK if accurate else MpcStatus.INACCURATE)
        return self._result(inputs[0], status, status_text, iterations, solve_time, cost,
                            False, states, inputs, soft)

    def _fall_back(self, x_hat: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
                   d: np.ndarray, kind: str, origin: np.ndarray, info: tuple) -> MpcResult:
        """The hover MPC's ladder (shifted plan, then LQR of the hover model at this yaw)."""
        status_text, iterations, solve_time = info[0], info[1], info[2]
        model = self.model
        frame = HeadingFrame().followed(x_hat[PSI] - model.x_op[PSI], 1e-12)
        x_h = frame.states_in(x_hat)
        o = np.array(model.x_op)
        o[0:3] = x_h[0:3]
        dx0 = x_h - o
        dx0[PSI] = wrap(dx0[PSI])
        target = np.array(x_ref[0])
        target[0:3] += origin
        target = frame.states_in(target) - o
        target[PSI] = wrap(target[PSI])
        xi_target = np.concatenate([target, u_ref[0] - model.u_op])
        w = self._disturbance.in_frame(d if d.size else None, kind, frame)
        status, states, inputs, u_cmd = self._fallback.step(
            x_hat, dx0, self._u_prev - model.u_op, xi_target, w, o, frame)
        self._plan = None
        self._forget()
        return self._result(u_cmd, status, status_text, iterations, solve_time, math.nan,
                            True, states, inputs, math.nan)

    def _result(self, u_cmd: np.ndarray, status: MpcStatus, solver_status: str,
                iterations: int, solve_time: float, cost: float, fallback: bool,
                states: np.ndarray, inputs: np.ndarray, soft: float) -> MpcResult:
        u_out = np.minimum(np.maximum(u_cmd, self._u_lb), self._u_ub)
        change = np.abs(u_out - u_cmd)
        self._u_prev = u_out
        return MpcResult(u=u_out, status=status, solver_status=solver_status,
                         iterations=int(iterations), solve_time=float(solve_time),
                         cost=float(cost), fallback=fallback,
                         clipped=bool((change > self._clip_tol).any()),
                         predicted_states=states, predicted_inputs=inputs,
                         clip_amount=float(change.max()), soft_violation=float(soft))

    def _solve(self, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
               xi_ref: np.ndarray, p_term: np.ndarray, d_in: np.ndarray, d_acc: np.ndarray,
               guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[Any, Any, tuple]:
        raise NotImplementedError

    @property
    def lqr_gain(self) -> np.ndarray:
        """Gain K (4, 16) of the fallback LQR (hover model)."""
        return self._fallback.gain.copy()


__all__ = ["MAX_LINEARIZATION_TILT", "ROTOR_MARGIN", "TrackingController", "TrackingTargets",
           "yaw_turn"]
