"""Linear MPC of the quadcopter (paper eqs. 19-37) as one sparse OSQP problem built once.

Decision vector (deviations from the operating point of the :class:`LinearModel`, moved each
step to the current position -- exact, since the dynamics do not depend on position)::

    z = [ x_1 .. x_N  (12 N) | v_0 .. v_{M-1}  (4 M) | s  (n_limits N) ]

with the blocked input ``u_i = v_{min(i, M-1)}`` (control horizon M: the inputs after the M-th
move are held, as in the MATLAB MPC toolbox the paper used) and one slack per soft limit and
prediction step. The cost (weights are squared, MATLAB style, eq. 25)::

    J = sum_{i=1..N}   |Wy (C_track x_i - r_i)|^2 + |Wv (vel(x_i) - vel_ref_i)|^2
      + sum_{i=0..N-1} |Wu (u_i - u_ref_i)|^2 + sum_{i=0..M-1} |Wdu (v_i - v_{i-1})|^2
      + [xi_N - xi_ref]^T (P_inf - Q_xi) [xi_N - xi_ref]     (optional terminal cost)
      + rho * sum(s)                                         (exact L1 penalty, soft limits)

where ``r_i`` and ``vel_ref_i`` are the reference's tracked outputs and velocity at
``t_k + i Ts`` (the velocity term is beyond the paper; ``r_i`` is optionally pulled to within
``max_reference_distance`` of the vehicle), ``v_{-1}`` the previously applied input,
``u_ref_i`` the steady-state input for the disturbance estimate plus the thrust feed-forward of
the reference's acceleration, ``xi_ref = [x_ref; u_ref]`` the matching full-state target at
step N (steady state + reference velocity + feed-forward tilt), and ``P_inf`` the DARE solution
of the rate-augmented system ``xi = [x; u_prev]`` (so that with M = N the terminal cost makes
the unconstrained MPC the infinite-horizon LQR). Constraint rows::

    x_{i+1} - Ad x_i - Bd v_b(i) = (Ad x_0 if i == 0) + Ed d     dynamics (l = u)
    u_lb - u_op <= v_j <= u_ub - u_op                            eqs. 28-30
    0 <= Minv (u_op + v_j) / W^2 <= 1                            optional motor limits
    lo - s_ik <= x_i[j] ,  x_i[j] <= hi + s_ik ,  s_ik >= 0      soft limits, eqs. 31-37

Per step only q, l and u change; the solver is warm-started from the shifted previous solution.
Every solve's status is checked; see :class:`MpcStatus` for the fallback ladder. The design,
the weights and measured performance are in ``docs/controller.md``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
import signal
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from quad_mpc.heading import (HeadingFrame, HeadingReference, check_angle, check_threshold,
                              wrap, wrap_array)
from quad_mpc.linearization import (LinearModel, disturbance_matrices, disturbance_size,
                                    mixer_inverse_matrix)
from quad_sim.dynamics import continuous_dynamics
from quad_sim.errors import ConfigError, SolverError
from quad_sim.params import VehicleParams, dataclass_from_mapping
from quad_sim.state import NU, NX, PSI, STATE_NAMES

_INF = math.inf

#: Largest prediction horizon N [steps] a config may ask for. The QP grows linearly in N
#: (measured 0.9 s and 230 MB to build at N = 3000), so a mistyped or hostile value (e.g. a
#: ``ros2 param set`` of mpc.N = 10**6) would freeze the process instead of being refused.
MAX_HORIZON = 1000
#: Largest OSQP ``scaling`` (Ruiz iterations; OSQP's default is 10): setup time grows linearly
#: with it (1.3 s at 1e5, ~20 min at 1e8).
MAX_SCALING = 100
#: Largest |entry| of a state estimate :meth:`MpcController.update` accepts [m, m/s, rad,
#: rad/s]. Far beyond any flight (1e6 km, 1e9 m/s), but it keeps every number of the QP many
#: orders of magnitude below OSQP's data limit; larger states make the linear prediction, and
#: float64 positions at metre resolution, meaningless.
MAX_STATE_MAGNITUDE = 1e9
#: OSQP treats data beyond this as infinite (OSQP_INFTY): ``update`` refuses it, prints
#: "Problem data validation" and keeps the previous data, so that ``solve`` would report the
#: previous step's solution as "solved". Such a step is handled as a failed solve instead.
_OSQP_DATA_LIMIT = 1e30


def _float_array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``, raising ConfigError (not numpy's TypeError,
    ValueError or OverflowError) for a dict, a string, a ragged list or a huge integer."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be an array of numbers, got {value!r}") from None


# ---------------------------------------------------------------------------- config
def _weights(name: str, value: Any, size: int | None) -> tuple[float, ...]:
    if np.isscalar(value):
        value = (value,) * (size or 1)
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be a list of numbers, got {value!r}") from None
    if size is not None and len(v) != size:
        raise ConfigError(f"{name} must have {size} entries, got {len(v)}")
    if not v or any(not math.isfinite(x) or x < 0.0 for x in v):
        raise ConfigError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def _soft_limits(value: Any) -> tuple[tuple[str, float, float], ...]:
    if value is None:
        return ()
    items = value.items() if isinstance(value, Mapping) else value
    out = {}
    try:
        for entry in items:
            name, bounds = (entry[0], entry[1:]) if len(entry) == 3 else entry
            lo, hi = bounds
            out[str(name)] = (lo, hi)
    except (TypeError, ValueError):
        raise ConfigError("soft_limits must map a state name to [lower, upper] "
                          f"(null = unbounded), got {value!r}") from None
    result = []
    for name, (lo, hi) in out.items():
        if name not in STATE_NAMES:
            raise ConfigError(f"soft_limits: unknown state {name!r}; allowed: {list(STATE_NAMES)}")
        lo = -_INF if lo is None else float(lo)
        hi = _INF if hi is None else float(hi)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi or (lo == -_INF and hi == _INF):
            raise ConfigError(f"soft_limits[{name!r}] needs lower < upper with at least one "
                              f"finite bound, got [{lo}, {hi}]")
        result.append((name, lo, hi))
    result.sort(key=lambda e: STATE_NAMES.index(e[0]))
    return tuple(result)


@dataclass(frozen=True)
class MpcConfig:
    """Settings of :class:`MpcController` (validated; build from YAML with ``from_mapping``).

    The defaults are the project's fast configuration (``config/fast.yaml``); the paper's is in
    ``config/paper.yaml``. See ``docs/controller.md`` for why each value was chosen.

    Attributes
    ----------
    Ts : float
        Sampling period [s]; must equal the LinearModel's.
    N : int
        Prediction horizon [steps].
    M : int
        Control horizon [steps], 1 <= M <= N; inputs after the M-th move are held.
    output_weights : sequence of float
        Wy, one per tracked output (default x, y, z, psi) [1/m, 1/rad]; squared in the cost.
    input_weights : sequence of 4 float
        Wu on ``u - u_ref`` (u_ref = steady-state input for the disturbance estimate plus the
        reference's thrust feed-forward) [1/N, 1/(N m)].
    input_rate_weights : sequence of 4 float
        Wdu on the move ``u_i - u_{i-1}`` per sample.
    velocity_weights : sequence of 3 float
        Wv on the velocity error ``vel_i - vel_ref_i`` (world NED) [s/m] (beyond the paper: damps
        position steps while the reference velocity keeps moving references unhindered).
    terminal_cost : bool
        Add the infinite-horizon (DARE) cost-to-go of the rate-augmented system at x_N.
    motor_constraints : bool
        Also constrain every rotor, 0 <= Omega_i^2 <= omega_max^2, through the inverse mixer
        (beyond the paper's box bounds on u, which are always applied).
    soft_limits : mapping state name -> [lower, upper]
        Soft state limits (NED/FRD, SI; null = unbounded side), e.g. ``{"phi": [-0.5, 0.5]}``.
    max_reference_distance : float
        Reference governor [m]: each previewed reference position farther than this from the
        current estimate is moved onto the sphere of this radius around it (0 = off). Keeps a
        far step inside the region where the linear model and the short horizon are valid;
        inactive while tracking (errors are then far smaller).
    max_yaw_error : float
        Yaw governor [rad]: the previewed yaw error is clipped to +-this (0 = off). A large
        heading change is then flown as a turn at a bounded pace, along which the heading frame
        keeps the model valid; the prediction holds the heading over the horizon, so a 3 rad
        turn at full rate makes it wrong (measured: the fast configuration lost the vehicle on a
        3 rad yaw step without the governor).
    yaw_frame_threshold : float
        [rad] The MPC works in a heading frame (quad_mpc.heading) that is re-centred on the
        current yaw whenever the yaw is more than this away from it, so the hover model is the
        exact linearization at that heading to within this angle (beyond the paper, whose model
        is linearized at one yaw). 0 = off: one linearization yaw, as in the paper. Soft limits
        on x, y, vx or vy need it off (they are per world axis).
    soft_penalty : float
        L1 penalty rho per unit of violation of each limit at each prediction step (exact, i.e.
        no violation when the limits can be met, once rho exceeds the constraint multipliers).
    eps_abs, eps_rel : float
        OSQP tolerances.
    max_iter : int
        OSQP iteration limit.
    time_limit : float
        OSQP wall-time limit per solve [s], 0 < time_limit < Ts.
    polishing : bool
        OSQP solution polishing (more accurate, costs a factorization per solve).
    check_termination : int
        OSQP checks convergence every this many iterations.
    adaptive_rho : bool
        OSQP adaptive step size (may refactor during a solve).
    rho : float
        OSQP initial ADMM step size.
    scaling : int
        OSQP Ruiz equilibration iterations (0 = off).
    fallback_steps : int
        K: after a failed solve, apply the previous plan for up to K steps, then the LQR.
    """

    Ts: float = 0.02
    N: int = 30
    M: int = 30
    output_weights: Any = (2.0, 2.0, 10.0, 1.0)
    input_weights: Any = (0.0, 3.0, 3.0, 0.0)
    input_rate_weights: Any = (1.0, 30.0, 30.0, 10.0)
    velocity_weights: Any = (2.0, 2.0, 3.0)
    terminal_cost: bool = True
    motor_constraints: bool = False
    soft_limits: Any = field(default_factory=lambda: {"phi": (-0.5, 0.5),
                                                      "theta": (-0.5, 0.5)})
    max_reference_distance: float = 5.0
    max_yaw_error: float = 1.0
    yaw_frame_threshold: float = 0.1
    soft_penalty: float = 100.0
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000
    time_limit: float = 0.01
    polishing: bool = False
    check_termination: int = 5
    adaptive_rho: bool = True
    rho: float = 0.1
    scaling: int = 1
    fallback_steps: int = 5

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        def integer(name: str, lo: int, hi: int | None = None) -> int:
            v = getattr(self, name)
            if (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo
                    or (hi is not None and v > hi)):
                allowed = f">= {lo}" if hi is None else f">= {lo} and <= {hi}"
                raise ConfigError(f"{name} must be an integer {allowed}, got {v!r}")
            return int(v)

        def positive(name: str) -> float:
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError, OverflowError):
                raise ConfigError(f"{name} must be a number, got {v!r}") from None
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"{name} must be finite and > 0, got {v!r}")
            return v

        def flag(name: str) -> bool:
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise ConfigError(f"{name} must be true or false, got {v!r}")
            return bool(v)

        put("Ts", positive("Ts"))
        put("N", integer("N", 1, MAX_HORIZON))
        put("M", integer("M", 1, MAX_HORIZON))
        if self.M > self.N:
            raise ConfigError(f"control horizon M = {self.M} must be <= prediction horizon "
                              f"N = {self.N}")
        put("output_weights", _weights("output_weights", self.output_weights, None))
        if max(self.output_weights) <= 0.0:
            raise ConfigError("output_weights: at least one tracked output needs a weight > 0")
        put("input_weights", _weights("input_weights", self.input_weights, NU))
        put("input_rate_weights", _weights("input_rate_weights", self.input_rate_weights, NU))
        put("velocity_weights", _weights("velocity_weights", self.velocity_weights, 3))
        for j in range(NU):
            if self.input_weights[j] == 0.0 and self.input_rate_weights[j] == 0.0:
                raise ConfigError(f"input u{j + 1} needs input_weights > 0 or "
                                  "input_rate_weights > 0 (else the QP is not strictly convex "
                                  "in that input)")
        for name in ("terminal_cost", "motor_constraints", "polishing", "adaptive_rho"):
            put(name, flag(name))
        put("soft_limits", _soft_limits(self.soft_limits))
        try:
            dist = float(self.max_reference_distance)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError("max_reference_distance must be a number [m] (0 = off), got "
                              f"{self.max_reference_distance!r}") from None
        if not (math.isfinite(dist) and dist >= 0.0):
            raise ConfigError(f"max_reference_distance must be finite and >= 0 m (0 = off), "
                              f"got {self.max_reference_distance!r}")
        put("max_reference_distance", dist)
        yaw_max = check_angle("max_yaw_error", self.max_yaw_error)
        put("max_yaw_error", yaw_max)
        put("yaw_frame_threshold", check_threshold(self.yaw_frame_threshold))
        horizontal = sorted({name for name, _, _ in self.soft_limits}
                            & {"x", "y", "vx", "vy", "psi"})
        if self.yaw_frame_threshold > 0.0 and horizontal:
            raise ConfigError(f"soft_limits on {horizontal} are per world axis and need "
                              "yaw_frame_threshold: 0 (the heading frame turns those axes)")
        for name in ("soft_penalty", "eps_abs", "eps_rel", "time_limit", "rho"):
            put(name, positive(name))
        if self.time_limit >= self.Ts:
            raise ConfigError(f"time_limit = {self.time_limit} s must be < Ts = {self.Ts} s")
        put("max_iter", integer("max_iter", 1))
        put("check_termination", integer("check_termination", 1))
        put("scaling", integer("scaling", 0, MAX_SCALING))
        put("fallback_steps", integer("fallback_steps", 0))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "MpcConfig":
        """Build from a dict (e.g. the YAML ``mpc:`` section); unknown keys are an error."""
        return dataclass_from_mapping(cls, data, "mpc config", "mpc setting")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict, suitable for YAML (soft limits as {name: [lo, hi]}, inf as null)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "soft_limits":
                v = {n: [None if math.isinf(lo) else lo, None if math.isinf(hi) else hi]
                     for n, lo, hi in v}
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    def osqp_settings(self) -> dict[str, Any]:
        """The OSQP settings this config implies."""
        return dict(eps_abs=self.eps_abs, eps_rel=self.eps_rel, max_iter=self.max_iter,
                    time_limit=self.time_limit, polishing=self.polishing,
                    check_termination=self.check_termination, adaptive_rho=self.adaptive_rho,
                    rho=self.rho, scaling=self.scaling, warm_starting=True, verbose=False)


# ---------------------------------------------------------------------------- result
class MpcStatus(enum.IntEnum):
    """Outcome of one controller step (0 = nominal; anything else is worth logging).

    OK            QP solved to tolerance; first move applied.
    INACCURATE    OSQP "solved inaccurate" (met relaxed tolerances); its first move applied.
    NO_REFERENCE  No reference: QP solved holding hover at the latched position and yaw.
    SHIFTED_PLAN  QP failed: the previous good plan, shifted, is applied (<= K steps).
    FALLBACK_LQR  QP failed and no usable plan: discrete LQR towards the reference/hold point.
    """

    OK = 0
    INACCURATE = 1
    NO_REFERENCE = 2
    SHIFTED_PLAN = 3
    FALLBACK_LQR = 4


@dataclass(frozen=True, eq=False)
class MpcResult:
    """What one :meth:`MpcController.update` produced (all arrays absolute, SI).

    Attributes
    ----------
    u : ndarray, shape (4,)
        Input to apply now; always finite and inside ``params.input_bounds()``.
    status : MpcStatus
    solver_status : str
        OSQP's status string of this step's solve (e.g. "solved", "maximum iterations
        reached").
    iterations : int
        OSQP iterations of this step's solve.
    solve_time : float
        OSQP run time of this step (update + solve + polish) [s].
    cost : float
        Value of the MPC cost J of the returned plan (nan for fallbacks).
    fallback : bool
        True for SHIFTED_PLAN and FALLBACK_LQR.
    clipped : bool
        The final clip to the input bounds moved some input by more than 1e-3 of its range.
    predicted_states : ndarray, shape (N+1, 12)
        Predicted states x_0 (= x_hat) .. x_N of the plan actually used.
    predicted_inputs : ndarray, shape (N, 4)
        Predicted inputs u_0 .. u_{N-1} of that plan.
    clip_amount : float
        Largest change the final clip made to u (any size) [N or N m].
    soft_violation : float
        Largest slack, i.e. predicted violation of a soft limit (0 when all are met).
    """

    u: np.ndarray
    status: MpcStatus
    solver_status: str
    iterations: int
    solve_time: float
    cost: float
    fallback: bool
    clipped: bool
    predicted_states: np.ndarray
    predicted_inputs: np.ndarray
    clip_amount: float = 0.0
    soft_violation: float = 0.0


# ---------------------------------------------------------------------------- controller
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

    Notes
    -----
    Call :meth:`update` once per sample. The controller remembers the last input it returned
    (for the rate penalty), the last good plan (for the fallback) and the solver's iterate
    (for the warm start); :meth:`reset` forgets them.
    """

    def __init__(self, model: LinearModel, config: MpcConfig,
                 params: VehicleParams) -> None:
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
        self.model, self.config, self.params = model, config, params
        n, m, N, M = NX, NU, config.N, config.M
        self._n, self._m, self._N, self._M, self._ny = n, m, N, M, ny
        self._u_lb, self._u_ub = params.input_bounds()
        self._u_range = self._u_ub - self._u_lb
        self._clip_tol = 1e-3 * self._u_range      # "clipped" = moved by > 0.1 % of the range

        self._wy2 = np.square(config.output_weights)
        self._m2wy2 = -2.0 * self._wy2
        self._wv2 = np.square(config.velocity_weights)
        self._use_wv = bool(np.any(self._wv2 > 0.0))
        # State weight of the stage cost: tracked outputs plus (optional) velocities.
        self._q_state = model.C_track.T @ np.diag(self._wy2) @ model.C_track
        self._q_state[3:6, 3:6] += np.diag(self._wv2)
        self._wu2 = np.square(config.input_weights)
        self._wdu2 = np.square(config.input_rate_weights)
        # Blocked input index of each prediction step and how often each move is used.
        self._block = np.minimum(np.arange(N), M - 1)
        self._count = np.bincount(self._block, minlength=M).astype(float)

        self._soft_idx = np.array([STATE_NAMES.index(nm) for nm, _, _ in config.soft_limits],
                                  dtype=int)
        self._soft_lo = np.array([lo for _, lo, _ in config.soft_limits])
        self._soft_hi = np.array([hi for _, _, hi in config.soft_limits])
        self._nlim = len(self._soft_idx)
        ns = self._nlim * N                 # one slack per soft limit and prediction step
        self._ns = ns

        # Steady-state target: [[Ad - I, Bd], [C, 0]] [x_s; u_s] = [-w; r] (least squares).
        ad, bd, ct = model.Ad, model.Bd, model.C_track
        kkt = np.block([[ad - np.eye(n), bd], [ct, np.zeros((ny, m))]])
        self._target_map = np.linalg.pinv(kkt)
        # Feed-forward: (phi, theta, du1) giving the reference acceleration at the reference
        # velocity through rows vx, vy, vz of the continuous model (invertible at hover).
        a_c, b_c = model.A, model.B
        self._a_vv = np.array(a_c[3:6, 3:6])
        self._ff_map = np.linalg.pinv(np.column_stack([a_c[3:6, 6], a_c[3:6, 7], b_c[3:6, 0]]))
        # Where each tracked output's reference comes from (position, velocity or yaw; the
        # reference of any other tracked state is its operating value, i.e. deviation 0).
        tracked = list(model.tracked)
        self._ref_pos = (np.array([k for k, i in enumerate(tracked) if i < 3], dtype=int),
                         np.array([i for i in tracked if i < 3], dtype=int))
        self._ref_vel = (np.array([k for k, i in enumerate(tracked) if 3 <= i < 6], dtype=int),
                         np.array([i - 3 for i in tracked if 3 <= i < 6], dtype=int))
        self._ref_yaw = tracked.index(PSI) if PSI in tracked else None
        self._tracked_idx = np.array(tracked, dtype=int)
        self._xyz_psi = tracked == [0, 1, 2, PSI]
        self._preview = config.Ts * np.arange(1, N + 1)
        self._zeros_n3 = np.zeros((N, 3))
        self._zeros_n3.setflags(write=False)
        self._target_w = -self._target_map[:, :n]           # multiplies w
        self._target_r = self._target_map[:, n:]            # multiplies r
        self._use_wu = bool(np.any(self._wu2 > 0.0))
        # (M, N) 0/1 matrix: which prediction steps use which blocked move.
        self._block_sum = np.zeros((M, N))
        self._block_sum[self._block, np.arange(N)] = 1.0

        self._lqr_gain, self._p_term = self._riccati()
        self._disturbance_cache: dict[str, np.ndarray] = {}
        self._zero_w = np.zeros(NX)
        self._zero_w.setflags(write=False)
        self._build_qp()
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _riccati(self) -> tuple[np.ndarray, np.ndarray]:
        """DARE of the rate-augmented system xi = [x; u_prev], move du = u - u_prev."""
        n, m = self._n, self._m
        ad, bd = self.model.Ad, self.model.Bd
        a = np.block([[ad, bd], [np.zeros((m, n)), np.eye(m)]])
        b = np.vstack([bd, np.eye(m)])
        q = scipy.linalg.block_diag(self._q_state, np.diag(self._wu2))
        # Without a rate weight on some input, a tiny one keeps R > 0 (the DARE needs it).
        r = np.diag(np.maximum(self._wdu2, 1e-8))
        try:
            p = scipy.linalg.solve_discrete_are(a, b, q, r)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ConfigError(f"LQR/terminal-cost DARE failed (are the tracked outputs enough "
                              f"to detect the plant?): {exc}") from None
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        return k, p - q

    def _build_qp(self) -> None:
        n, m, N, M, ns = self._n, self._m, self._N, self._M, self._ns
        cfg, model = self.config, self.model
        ad, bd = model.Ad, model.Bd
        nxv, nuv = n * N, m * M
        nz = nxv + nuv + ns
        self._nz, self._nxv, self._nuv = nz, nxv, nuv

        # ---- cost: J = z^T H z + g^T z + c  ->  OSQP P = 2 H, q = g.
        qx = self._q_state
        h_x = sp.kron(sp.eye(N), qx, format="lil")
        t = self._p_term
        if cfg.terminal_cost:
            h_x[nxv - n:, nxv - n:] = qx + t[:n, :n]
        h_u = sp.lil_matrix((nuv, nuv))
        for j in range(M):
            blk = np.diag(self._count[j] * self._wu2 + self._wdu2 * (2.0 if j < M - 1 else 1.0))
            h_u[j * m:(j + 1) * m, j * m:(j + 1) * m] = blk
            if j < M - 1:
                h_u[j * m:(j + 1) * m, (j + 1) * m:(j + 2) * m] = -np.diag(self._wdu2)
                h_u[(j + 1) * m:(j + 2) * m, j * m:(j + 1) * m] = -np.diag(self._wdu2)
        if cfg.terminal_cost:
            h_u[nuv - m:, nuv - m:] = h_u[nuv - m:, nuv - m:].toarray() + t[n:, n:]
        h = sp.block_diag([h_x, h_u, sp.csc_matrix((ns, ns))], format="lil")
        if cfg.terminal_cost:
            h[nxv - n:nxv, nz - ns - m:nz - ns] = t[:n, n:]
            h[nz - ns - m:nz - ns, nxv - n:nxv] = t[n:, :n]
        p_full = sp.csc_matrix(2.0 * h)

        # ---- constraints
        rows: list[sp.spmatrix] = []
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        # Dynamics: x_{i+1} - Ad x_i - Bd v_b(i) = rhs_i.
        a_xx = sp.eye(nxv) - sp.kron(sp.eye(N, k=-1), ad)
        sel = sp.csr_matrix((np.ones(N), (np.arange(N), self._block)), shape=(N, M))
        a_xu = -sp.kron(sel, bd)
        rows.append(sp.hstack([a_xx, a_xu, sp.csc_matrix((nxv, ns))]))
        lo.append(np.zeros(nxv))
        hi.append(np.zeros(nxv))
        # Input box bounds on every move (eqs. 28-30).
        rows.append(sp.hstack([sp.csc_matrix((nuv, nxv)), sp.eye(nuv), sp.csc_matrix((nuv, ns))]))
        lo.append(np.tile(self._u_lb - model.u_op, M))
        hi.append(np.tile(self._u_ub - model.u_op, M))
        n_motor = 0
        if cfg.motor_constraints:
            w2 = self.params.omega_max ** 2
            # Rows in fractions of omega_max^2. OSQP's termination test is absolute per row
            # (eps_abs + eps_rel * largest vector norm, ~1e-2 for a 100 m plan), so rotors
            # may exceed the limit by that much; the plant saturates them anyway. Rows in
            # percent would be 100x tighter but took about 10x the iterations in a trial.
            minv = mixer_inverse_matrix(self.params) / w2
            rows.append(sp.hstack([sp.csc_matrix((nuv, nxv)), sp.kron(sp.eye(M), minv),
                                   sp.csc_matrix((nuv, ns))]))
            base = minv @ model.u_op
            lo.append(np.tile(-base, M))
            hi.append(np.tile(1.0 - base, M))
            n_motor = nuv
        # Soft limits, one slack s_ik >= 0 per limit k and step i (slack index k N + i) and one
        # block of N rows per (limit, side):
        #   lower side  x_i[j] + s_ik >= lo_k,   upper side  x_i[j] - s_ik <= hi_k  (deviations).
        n_soft_blocks = 0
        row0 = sum(r.shape[0] for r in rows)
        # Limits on x, y, z depend on the moving origin (see update): (rows, state, bound).
        self._position_soft_rows: list[tuple[slice, bool, int, float]] = []
        for k, (j, l_k, u_k) in enumerate(zip(self._soft_idx, self._soft_lo, self._soft_hi)):
            for sign, bound in ((+1.0, l_k), (-1.0, u_k)):
                if math.isinf(bound):
                    continue
                sel_x = sp.csr_matrix((np.ones(N), (np.arange(N), np.arange(N) * n + j)),
                                      shape=(N, nxv))
                sel_s = sp.csr_matrix((np.full(N, sign), (np.arange(N), k * N + np.arange(N))),
                                      shape=(N, ns))
                rows.append(sp.hstack([sel_x, sp.csc_matrix((N, nuv)), sel_s]))
                b = bound - model.x_op[j]
                lo.append(np.full(N, b if sign > 0 else -_INF))
                hi.append(np.full(N, _INF if sign > 0 else b))
                if j < 3:
                    rs = slice(row0 + n_soft_blocks * N, row0 + (n_soft_blocks + 1) * N)
                    self._position_soft_rows.append((rs, sign > 0, int(j), float(bound)))
                n_soft_blocks += 1
        if ns:
            rows.append(sp.hstack([sp.csc_matrix((ns, nxv + nuv)), sp.eye(ns)]))
            lo.append(np.zeros(ns))
            hi.append(np.full(ns, _INF))
        a_mat = sp.vstack(rows, format="csc")
        self._l = np.concatenate(lo)
        self._u = np.concatenate(hi)
        self._a_mat = a_mat

        # Linear cost pieces that do not change: the slack penalty.
        self._q = np.zeros(nz)
        self._q[nxv + nuv:] = cfg.soft_penalty

        # Shift permutations for the warm start (block i <- block i+1, last block repeated).
        xs = np.concatenate([np.arange(n) + n * min(i + 1, N - 1) for i in range(N)])
        us = np.concatenate([np.arange(m) + m * min(j + 1, M - 1) for j in range(M)])
        step = np.minimum(np.arange(N) + 1, N - 1)           # i <- i+1 within N-blocks
        ss = np.concatenate([k * N + step for k in range(self._nlim)] or [np.zeros(0, int)])
        self._shift_z = np.concatenate([xs, nxv + us, nxv + nuv + ss]).astype(int)
        n_rows = a_mat.shape[0]
        ys = [xs, nxv + us]
        off = nxv + nuv
        if n_motor:
            ys.append(off + us)
            off += n_motor
        for blk in range(n_soft_blocks):
            ys.append(off + blk * N + step)
        off += n_soft_blocks * N
        ys.append(off + ss)
        self._shift_y = np.concatenate(ys).astype(int)
        if len(self._shift_y) != n_rows:
            raise SolverError("internal error: dual shift map has the wrong size")

        self._solver = osqp.OSQP()
        try:
            self._solver.setup(P=sp.triu(p_full, format="csc"), q=self._q.copy(), A=a_mat,
                               l=self._l.copy(), u=self._u.copy(), **cfg.osqp_settings())
        except Exception as exc:  # osqp raises ValueError / OSQPException on bad data
            raise SolverError(f"OSQP setup failed: {exc}") from exc

    def _disturbance_term(self, disturbance: np.ndarray | None, kind: str) -> np.ndarray:
        """The per-step additive term w = Ed d of the prediction model, shape (12,)."""
        if kind == "output":
            raise ConfigError("the MPC cannot use an 'output' disturbance model (it is not "
                              "detectable for this plant); use 'input' or 'acceleration'")
        cached = self._disturbance_cache.get(kind)
        if cached is not None and disturbance is not None and cached.shape[1] > 0:
            d = _float_array("disturbance", disturbance)
            if d.shape == (cached.shape[1],) and math.isfinite(d.sum()):
                return cached @ d
        nd = disturbance_size(self.model, kind)       # ConfigError for an unknown model
        if nd == 0:
            if disturbance is not None and np.size(disturbance) != 0:
                raise ConfigError(f"disturbance model 'none' takes no disturbance, got "
                                  f"{np.size(disturbance)} values")
            return self._zero_w
        if disturbance is None:
            raise ConfigError(f"disturbance model {kind!r} needs a disturbance of shape "
                              f"({nd},), got None")
        d = _float_array(f"disturbance for model {kind!r}", disturbance)
        if d.shape != (nd,) or not np.all(np.isfinite(d)):
            raise ConfigError(f"disturbance for model {kind!r} must be finite with shape "
                              f"({nd},), got shape {d.shape}")
        ed = self._disturbance_cache.get(kind)
        if ed is None:
            ed = self._disturbance_cache[kind] = disturbance_matrices(self.model, kind)[0]
        return ed @ d

    # ------------------------------------------------------------------ runtime
    def reset(self) -> None:
        """Forget the previous input, plan, warm start and hold point."""
        self._u_prev = np.array(self.model.u_op)
        self._plan_states: np.ndarray | None = None
        self._plan_inputs: np.ndarray | None = None
        self._plan_age = 0
        self._good_z: np.ndarray | None = None
        self._good_y: np.ndarray | None = None
        self._hold: np.ndarray | None = None     # world state held without a reference
        self._frame = HeadingFrame()
        # Adaptive rho changes OSQP's step size during solves: set it back, or a reset
        # controller would not repeat a fresh one's solves (measured: 0.047 apart in u).
        self._solver.update_settings(rho=self.config.rho)
        self._cold_start()

    def _cold_start(self) -> None:
        """Warm start from zero, except the multipliers of s >= 0, which start at their value
        when no soft limit is active (-rho): ADMM would otherwise need hundreds of iterations
        to grow them from 0 to the large exact-penalty weight."""
        y = np.zeros(self._a_mat.shape[0])
        if self._ns:
            y[-self._ns:] = -self.config.soft_penalty
        self._solver.warm_start(x=np.zeros(self._nz), y=y)

    def update_solver_settings(self, **settings: Any) -> None:
        """Change OSQP settings at run time (e.g. ``max_iter``, ``time_limit``).

        Raises
        ------
        ConfigError
            Unknown setting or a time limit not below Ts.
        """
        if "time_limit" in settings and not 0.0 < float(settings["time_limit"]) < self.config.Ts:
            raise ConfigError(f"time_limit must be in (0, Ts = {self.config.Ts}) s")
        try:
            self._solver.update_settings(**settings)
        except ValueError as exc:
            raise ConfigError(f"bad OSQP setting: {exc}") from None

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only, not by the wall-clock ``time_limit``.

        A wall-clock limit makes the result depend on machine load, so lockstep and
        in-process runs (which must agree bit for bit) use this; real-time control keeps the
        configured ``time_limit``.
        """
        self._solver.update_settings(time_limit=1e10 if on else self.config.time_limit)

    def _references(self, t: float, x_hat: np.ndarray, reference: Any, origin: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """References at t + i Ts, i = 1..N.

        Returns
        -------
        r_dev : ndarray, shape (N, ny)
            Tracked outputs in deviation coordinates (relative to ``origin``, shape (12,)).
        vel, acc : ndarray, shape (N, 3)
            Reference velocity [m/s] and acceleration [m/s^2] (zero when holding).
        """
        model, N = self.model, self._N
        if reference is None:
            if self._hold is None:
                self._hold = self._frame.states_out(x_hat)     # kept in world coordinates
            hold = self._frame.states_in(self._hold)
            pos = np.broadcast_to(hold[0:3], (N, 3))
            vel = acc = self._zeros_n3
            yaw = np.full(N, hold[PSI])
        else:
            self._hold = None
            s = reference.sample_many(t + self._preview)
            pos = _float_array("reference position samples", s.position)
            vel = _float_array("reference velocity samples", s.velocity)
            acc = _float_array("reference acceleration samples", s.acceleration)
            yaw = _float_array("reference yaw samples", s.yaw)
            if (pos.shape != (N, 3) or vel.shape != (N, 3) or acc.shape != (N, 3)
                    or yaw.shape != (N,)):
                raise ConfigError(f"reference.sample_many returned shapes {pos.shape}, "
                                  f"{vel.shape}, {acc.shape}, {yaw.shape}; expected ({N}, 3) "
                                  f"for position, velocity, acceleration and ({N},) for yaw")
            # One finiteness test for all four (a sum of finite numbers can only overflow).
            if not math.isfinite(pos.sum() + vel.sum() + acc.sum() + yaw.sum()):
                for name, arr in (("position", pos), ("velocity", vel),
                                  ("acceleration", acc), ("yaw", yaw)):
                    if not np.isfinite(arr).all():
                        raise ConfigError(f"reference {name} samples must be finite")
        dmax = self.config.max_reference_distance
        if dmax > 0.0:
            # Reference governor: pull far reference points onto the sphere of radius dmax.
            delta = pos - x_hat[0:3]
            dist2 = np.einsum("ij,ij->i", delta, delta)
            far = dist2 > dmax * dmax
            if far.any():
                pos = np.array(pos)
                pos[far] = x_hat[0:3] + delta[far] * (dmax / np.sqrt(dist2[far]))[:, None]
        yaw_now = x_hat[PSI]
        yaw_max = self.config.max_yaw_error
        if self._xyz_psi:
            # The default outputs (x, y, z, psi): plain slices, no fancy indexing.
            r_dev = np.empty((N, 4))
            np.subtract(pos, origin[0:3], out=r_dev[:, 0:3])
            r_dev[:, 3] = wrap_array(yaw - yaw_now)
            if yaw_max:
                np.clip(r_dev[:, 3], -yaw_max, yaw_max, out=r_dev[:, 3])
            r_dev[:, 3] += wrap(yaw_now - model.x_op[PSI])
            return r_dev, vel, acc
        r_dev = np.zeros((N, self._ny))
        if self._ref_pos[0].size:
            r_dev[:, self._ref_pos[0]] = pos[:, self._ref_pos[1]] - origin[self._ref_pos[1]]
        if self._ref_vel[0].size:
            r_dev[:, self._ref_vel[0]] = vel[:, self._ref_vel[1]]
        if self._ref_yaw is not None:
            # Yaw error wrapped relative to the current yaw, expressed relative to the op yaw.
            err = wrap_array(yaw - yaw_now)
            if yaw_max:
                err = np.clip(err, -yaw_max, yaw_max)
            r_dev[:, self._ref_yaw] = wrap(yaw_now - model.x_op[PSI]) + err
        return r_dev, vel, acc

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
        disturbance_model : {"none", "input", "acceleration"}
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
        try:
            t = float(t)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"t must be a number [s], got {t!r}") from None
        x_hat = _float_array("x_hat", x_hat)
        if x_hat.shape != (NX,) or not math.isfinite(x_hat.sum()) or not math.isfinite(t):
            raise ConfigError(f"x_hat must be finite with shape ({NX},) and t finite; got "
                              f"shape {x_hat.shape}, t = {t}")
        if not np.abs(x_hat).max() <= MAX_STATE_MAGNITUDE:
            raise ConfigError(f"x_hat entries must be within +-{MAX_STATE_MAGNITUDE:g} (SI "
                              f"units); got {x_hat} (a state the linear MPC cannot handle)")
        model, cfg = self.model, self.config
        # The heading frame (quad_mpc.heading): from here on x_hat, the reference, the
        # disturbance and the plan are in it; results go back to world coordinates.
        x_world = x_hat
        frame = self._frame.followed(x_world[PSI] - model.x_op[PSI], cfg.yaw_frame_threshold)
        if frame is not self._frame:
            self._frame = frame
            self._good_z = None          # the warm start was in the previous frame
        if not frame.identity:
            x_hat = frame.states_in(x_world)
            if reference is not None:
                reference = HeadingReference(reference, frame)
        w = self._disturbance_term(disturbance, disturbance_model)
        if not frame.identity and disturbance_model == "acceleration":
            # (validated above) its horizontal components are world axes
            w = self._disturbance_term(frame.disturbance_in(
                np.asarray(disturbance, dtype=float), "acceleration"), "acceleration")
        n, N, M, nxv, nuv = self._n, self._N, self._M, self._nxv, self._nuv
        # Deviation coordinates are taken about the operating point moved to the current
        # position (exact: the dynamics do not depend on position). The QP's variables thus
        # stay small wherever the vehicle is, and so do OSQP's relative tolerances.
        origin = np.array(model.x_op)
        origin[0:3] = x_hat[0:3]
        no_ref = reference is None
        r_dev, vel, acc = self._references(t, x_hat, reference, origin)

        dx0 = x_hat - origin
        dx0[PSI] = wrap(dx0[PSI])
        du_prev = self._u_prev - model.u_op
        # Targets: the steady state (x_s, u_s) that holds the tracked reference against the
        # disturbance, plus the feed-forward (roll, pitch, thrust) that the reference's
        # velocity and acceleration need in the linear model. Used as the centre of the input
        # weight (every step), of the terminal cost (step N) and of the LQR fallback (step 1).
        steady = self._target_r @ r_dev[[-1, 0]].T            # (16, 2): steps N and 1
        steady += (self._target_w @ w)[:, None]
        ff = (acc - vel @ self._a_vv.T) @ self._ff_map.T       # (N, 3): phi, theta, du1
        xi_end = self._full_target(steady[:, 0], vel[-1], ff[-1])
        self._xi_first = (steady[:, 1], vel[0], ff[0])

        # ---- linear cost: J = z^T H z + q^T z + const
        q = self._q
        qx = q[:nxv].reshape(N, n)
        qx[:] = 0.0
        if self._xyz_psi:
            np.multiply(r_dev[:, 0:3], self._m2wy2[0:3], out=qx[:, 0:3])
            np.multiply(r_dev[:, 3], self._m2wy2[3], out=qx[:, PSI])
        else:
            qx[:, self._tracked_idx] = self._m2wy2 * r_dev
        qu = q[nxv:nxv + nuv].reshape(M, NU)
        const = float(np.einsum("ij,j,ij->", r_dev, self._wy2, r_dev)
                      + self._wdu2 @ (du_prev * du_prev))
        if self._use_wv:
            qx[:, 3:6] -= 2.0 * self._wv2 * vel
            const += float(np.einsum("ij,j,ij->", vel, self._wv2, vel))
        if self._use_wu:
            u_ref = np.empty((N, NU))
            u_ref[:] = steady[n:, 0]
            u_ref[:, 0] += ff[:, 2]
            # Moves used by several steps collect those steps' centres (identity when M == N).
            summed = u_ref if M == N else self._block_sum @ u_ref
            np.multiply(summed, -2.0 * self._wu2, out=qu)
            const += float(np.einsum("ij,j,ij->", u_ref, self._wu2, u_ref))
        else:
            qu[:] = 0.0
        qu[0] -= 2.0 * self._wdu2 * du_prev
        if cfg.terminal_cost:
            g = -2.0 * (self._p_term @ xi_end)
            qx[-1] += g[:n]
            qu[-1] += g[n:]
            const += float(xi_end @ self._p_term @ xi_end)

        # ---- dynamics right-hand side (l = u): Ad x_0 + w, then w
        l, u = self._l, self._u
        rhs = l[:nxv].reshape(N, n)
        rhs[:] = w
        rhs[0] += model.Ad @ dx0
        u[:nxv] = l[:nxv]
        for rows, lower, j, bound in self._position_soft_rows:
            (l if lower else u)[rows] = bound - origin[j]

        solver = self._solver
        # A reference, disturbance or weight large enough to push the QP data past OSQP's
        # limit: OSQP would keep the previous data and report its solution (see
        # _OSQP_DATA_LIMIT). Only q and the dynamics rows change with such inputs.
        if not (np.abs(q).max() < _OSQP_DATA_LIMIT
                and np.abs(l[:nxv]).max() < _OSQP_DATA_LIMIT):
            return self._failed_step(x_world, dx0, du_prev, w, origin,
                                     "not solved: QP data beyond OSQP's range")
        solver.update(q=q, l=l, u=u)
        if self._good_z is not None:
            z_ws = self._good_z[self._shift_z]
            z_ws[:nxv].reshape(N, n)[:, 0:3] -= origin[0:3] - self._good_origin
            solver.warm_start(x=z_ws, y=self._good_y[self._shift_y])
        elif M == N:
            # No previous solution: start the primal from the LQR roll-out, a much better
            # guess than zero after a reference jump (fewer iterations on the first step);
            # with move blocking the LQR moves are a poor plan, so zero is kept there.
            states0, inputs0, _ = self._lqr_rollout(
                dx0, du_prev, self._full_target(*self._xi_first), w, origin)
            z0 = np.zeros(self._nz)
            z0[:nxv] = (states0[1:] - origin).ravel()
            z0[nxv:nxv + nuv] = (inputs0[:M] - model.u_op).ravel()
            y0 = np.zeros(self._a_mat.shape[0])
            if self._ns:
                y0[-self._ns:] = -cfg.soft_penalty
            solver.warm_start(x=z0, y=y0)
        res = solver.solve(raise_error=False)
        info = res.info
        status_val = info.status_val
        if status_val == osqp.SolverStatus.OSQP_SIGINT:
            # OSQP replaced the SIGINT handler during the solve and swallowed the signal:
            # hand it on, so that Python's handler (KeyboardInterrupt, a node's stop flag)
            # runs as if the solver had not been there. The step itself is a failed solve.
            # Process-directed (not raise_signal): a node blocks SIGINT in this thread and
            # takes it in a dedicated waiting thread.
            os.kill(os.getpid(), signal.SIGINT)
        z = None
        if status_val in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            if (res.x is not None and math.isfinite(res.x.sum())
                    and math.isfinite(res.y.sum())):
                z = np.array(res.x)

        if z is not None:
            states = np.empty((N + 1, n))
            states[0] = dx0
            states[1:] = z[:nxv].reshape(N, n)
            states += origin
            states = frame.states_out(states)   # the plan is kept in world coordinates
            states[0] = x_world
            v = z[nxv:nxv + nuv].reshape(M, NU)
            inputs = v[self._block] + model.u_op
            if no_ref:
                status = MpcStatus.NO_REFERENCE
            elif status_val == osqp.SolverStatus.OSQP_SOLVED:
                status = MpcStatus.OK
            else:
                status = MpcStatus.INACCURATE
            cost = float(info.obj_val) + const      # obj_val = z^T H z + q^T z
            self._good_z, self._good_y, self._good_origin = z, np.array(res.y), origin[0:3]
            self._plan_states, self._plan_inputs, self._plan_age = states, inputs, 0
            u_cmd = inputs[0]
            soft = float(z[nxv + nuv:].max()) if self._ns else 0.0
            return self._result(u_cmd, status, str(info.status), int(info.iter),
                                float(info.run_time), cost, False, states, inputs, soft)
        return self._failed_step(x_world, dx0, du_prev, w, origin, str(info.status),
                                 int(info.iter), float(info.run_time))

    def _failed_step(self, x_hat: np.ndarray, dx0: np.ndarray, du_prev: np.ndarray,
                     w: np.ndarray, origin: np.ndarray, solver_status: str,
                     iterations: int = 0, solve_time: float = 0.0) -> MpcResult:
        """The fallback ladder after a failed (or skipped) solve: shifted plan, then LQR.

        ``x_hat`` is in world coordinates; ``dx0``, ``w`` and ``origin`` in the heading frame.
        """
        model, N = self.model, self._N
        self._plan_age += 1
        K = self.config.fallback_steps
        if self._plan_inputs is not None and self._plan_age <= min(K, N - 1):
            status = MpcStatus.SHIFTED_PLAN
            a = self._plan_age
            inputs = np.vstack([self._plan_inputs[a:],
                                np.repeat(self._plan_inputs[-1:], a, axis=0)])
            states = np.vstack([self._plan_states[a:],
                                np.repeat(self._plan_states[-1:], a, axis=0)])
            states[0] = x_hat
        else:
            status = MpcStatus.FALLBACK_LQR
            states, inputs, lqr_u0 = self._lqr_rollout(
                dx0, du_prev, self._full_target(*self._xi_first), w, origin)
            states = self._frame.states_out(states)
        if self._good_z is None:
            # Do not let a diverged iterate seed the next solve.
            self._cold_start()
        states[0] = x_hat
        u_cmd = lqr_u0 if status == MpcStatus.FALLBACK_LQR else inputs[0]
        if not np.all(np.isfinite(u_cmd)):
            u_cmd = np.array(model.u_op)
        return self._result(u_cmd, status, solver_status, iterations, solve_time, math.nan,
                            True, states, inputs, math.nan)

    def _result(self, u_cmd: np.ndarray, status: MpcStatus, solver_status: str,
                iterations: int, solve_time: float, cost: float, fallback: bool,
                states: np.ndarray, inputs: np.ndarray, soft: float) -> MpcResult:
        """Clip ``u_cmd`` to the input bounds, remember it and pack the result."""
        u_out = np.minimum(np.maximum(u_cmd, self._u_lb), self._u_ub)
        change = np.abs(u_out - u_cmd)
        clip_amount = float(change.max())
        clipped = bool((change > self._clip_tol).any())
        self._u_prev = u_out
        return MpcResult(u=u_out, status=status, solver_status=solver_status,
                         iterations=iterations, solve_time=solve_time, cost=cost,
                         fallback=fallback, clipped=clipped, predicted_states=states,
                         predicted_inputs=inputs, clip_amount=clip_amount, soft_violation=soft)

    def _full_target(self, steady: np.ndarray, vel: np.ndarray, ff: np.ndarray) -> np.ndarray:
        """xi target [x (12); u (4)] (deviations): steady state + reference velocity + ff."""
        xi = np.array(steady)
        xi[3:6] += vel
        xi[6:8] += ff[:2]
        xi[NX] += ff[2]
        return xi

    def _lqr_rollout(self, dx0: np.ndarray, du_prev: np.ndarray, xi_s: np.ndarray,
                     w: np.ndarray, origin: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Discrete LQR (rate-augmented, gain computed once) on the linear model, N steps.

        Returns
        -------
        states : ndarray, shape (N+1, 12)
            Predicted states (absolute) with the clipped LQR inputs.
        inputs : ndarray, shape (N, 4)
            The clipped LQR inputs (absolute).
        u0 : ndarray, shape (4,)
            The unclipped first LQR input (the final clip of :meth:`update` reports it).
        """
        model, N = self.model, self._N
        xi = np.concatenate([dx0, du_prev])
        states = np.empty((N + 1, NX))
        inputs = np.empty((N, NU))
        lo, hi = self._u_lb - model.u_op, self._u_ub - model.u_op
        u0 = None
        for i in range(N):
            u_i = xi[NX:] - self._lqr_gain @ (xi - xi_s)
            if u0 is None:
                u0 = u_i + model.u_op
            u_i = np.clip(u_i, lo, hi)
            states[i] = xi[:NX]
            inputs[i] = u_i
            xi = np.concatenate([model.Ad @ xi[:NX] + model.Bd @ u_i + w, u_i])
        states[N] = xi[:NX]
        states += origin
        inputs += model.u_op
        return states, inputs, u0

    @property
    def lqr_gain(self) -> np.ndarray:
        """Gain K (4, 16) of the fallback LQR: ``du = -K ([dx; du_prev] - [x_s; u_s])``."""
        return self._lqr_gain.copy()

    @property
    def qp_size(self) -> tuple[int, int, int]:
        """(variables, constraints, nonzeros of A) of the QP."""
        return self._nz, self._a_mat.shape[0], self._a_mat.nnz


__all__ = ["MpcConfig", "MpcController", "MpcResult", "MpcStatus"]
