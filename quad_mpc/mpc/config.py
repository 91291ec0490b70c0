"""Settings of the MPC (:class:`MpcConfig`) and the checks that validate them."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from quad_mpc.heading import check_angle, check_threshold
from quad_sim.errors import ConfigError
from quad_sim.params import dataclass_from_mapping
from quad_sim.state import NU, STATE_NAMES

_INF = math.inf

#: Largest prediction horizon N [steps] a config may ask for. The QP grows linearly in N
#: (measured 0.9 s and 230 MB to build at N = 3000), so a mistyped or hostile value (e.g. a
#: ``ros2 param set`` of mpc.N = 10**6) would freeze the process instead of being refused.
MAX_HORIZON = 1000
#: Largest OSQP ``scaling`` (Ruiz iterations; OSQP's default is 10): setup time grows linearly
#: with it (1.3 s at 1e5, ~20 min at 1e8).
MAX_SCALING = 100
#: QP backends (MpcConfig.solver).
SOLVERS = ("osqp", "daqp")


def float_array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``, raising ConfigError (not numpy's TypeError,
    ValueError or OverflowError) for a dict, a string, a ragged list or a huge integer."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be an array of numbers, got {value!r}") from None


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
    model : {"hover", "ltv", "nmpc"}
        Prediction model (:mod:`quad_mpc.mpc.models`): the hover linearization, the
        linear time-varying MPC or the nonlinear MPC; checked when the controller is built.
    solver : {"osqp", "daqp"}
        QP backend: OSQP on the sparse QP, or DAQP (dual active set) on the QP condensed onto
        the moves (N <= 200). The OSQP settings above apply to OSQP only; DAQP takes
        ``max_iter`` and ``time_limit`` and solves to rounding.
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
    model: str = "hover"
    solver: str = "osqp"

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
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver must be one of {list(SOLVERS)}, got {self.solver!r}")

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


__all__ = ["MAX_HORIZON", "MAX_SCALING", "MpcConfig", "SOLVERS", "float_array"]
