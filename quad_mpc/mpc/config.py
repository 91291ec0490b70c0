"""Settings of the MPC (:class:`MpcConfig`): the runtime object of the schema's ``mpc:``
section (:class:`quad_mpc.config.mpc.MpcSchema`), which declares and validates them."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_sim.config.base import adopt, build, defaults, validate
from quad_mpc.config.mpc import MAX_HORIZON, MAX_SCALING, MpcSchema
from quad_sim.errors import ConfigError

_DEFAULTS = defaults(MpcSchema)


def float_array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``, raising ConfigError (not numpy's TypeError,
    ValueError or OverflowError) for a dict, a string, a ragged list or a huge integer."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} must be an array of numbers, got {value!r}") from None


@dataclass(frozen=True)
class MpcConfig:
    """Settings of :class:`MpcController` (validated by :class:`MpcSchema`; build from YAML
    with ``from_mapping``).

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
        linear time-varying MPC or the nonlinear MPC.
    solver : {"osqp", "daqp"}
        QP backend: OSQP on the sparse QP, or DAQP (dual active set) on the QP condensed onto
        the moves (N <= 200). The OSQP settings above apply to OSQP only; DAQP takes
        ``max_iter`` and ``time_limit`` and solves to rounding.
    """

    Ts: float = _DEFAULTS["Ts"]
    N: int = _DEFAULTS["N"]
    M: int = _DEFAULTS["M"]
    output_weights: Any = _DEFAULTS["output_weights"]
    input_weights: Any = _DEFAULTS["input_weights"]
    input_rate_weights: Any = _DEFAULTS["input_rate_weights"]
    velocity_weights: Any = _DEFAULTS["velocity_weights"]
    terminal_cost: bool = _DEFAULTS["terminal_cost"]
    motor_constraints: bool = _DEFAULTS["motor_constraints"]
    soft_limits: Any = _DEFAULTS["soft_limits"]
    max_reference_distance: float = _DEFAULTS["max_reference_distance"]
    max_yaw_error: float = _DEFAULTS["max_yaw_error"]
    yaw_frame_threshold: float = _DEFAULTS["yaw_frame_threshold"]
    soft_penalty: float = _DEFAULTS["soft_penalty"]
    eps_abs: float = _DEFAULTS["eps_abs"]
    eps_rel: float = _DEFAULTS["eps_rel"]
    max_iter: int = _DEFAULTS["max_iter"]
    time_limit: float = _DEFAULTS["time_limit"]
    polishing: bool = _DEFAULTS["polishing"]
    check_termination: int = _DEFAULTS["check_termination"]
    adaptive_rho: bool = _DEFAULTS["adaptive_rho"]
    rho: float = _DEFAULTS["rho"]
    scaling: int = _DEFAULTS["scaling"]
    fallback_steps: int = _DEFAULTS["fallback_steps"]
    model: str = _DEFAULTS["model"]
    solver: str = _DEFAULTS["solver"]

    def __post_init__(self) -> None:
        adopt(self, MpcSchema, "mpc")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "MpcConfig":
        """Build from a dict (e.g. the YAML ``mpc:`` section); unknown keys are an error."""
        return build(cls, validate(MpcSchema, data, "mpc"))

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


__all__ = ["MAX_HORIZON", "MAX_SCALING", "MpcConfig", "float_array"]
