"""MPC schema: horizon, weights, limits, governors and the OSQP settings.

Why each default was chosen: docs/controller.md. The defaults are the project's fast
configuration (``config/fast.yaml``); the paper's is ``config/paper.yaml``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import BeforeValidator, Field, field_validator, model_validator

from quad_sim.config.base import Flag, Integer, Real, Schema, quantity
from quad_sim.state import NU, STATE_NAMES

#: Largest prediction horizon N [steps] a config may ask for. The QP grows linearly in N
#: (measured 0.9 s and 230 MB to build at N = 3000), so a mistyped or hostile value (e.g. a
#: ``ros2 param set`` of mpc.N = 10**6) would freeze the process instead of being refused.
MAX_HORIZON = 1000
#: Largest OSQP ``scaling`` (Ruiz iterations; OSQP's default is 10): setup time grows linearly
#: with it (1.3 s at 1e5, ~20 min at 1e8).
MAX_SCALING = 100

NonNegativeReal = Annotated[Real, Field(ge=0.0)]
PositiveReal = Annotated[Real, Field(gt=0.0)]


def _broadcast(size: int):
    """A single number means the same weight for every entry (as the YAML files allow)."""
    def spread(value: Any) -> Any:
        return (value,) * size if np.isscalar(value) and not isinstance(value, str) else value
    return BeforeValidator(spread)


def _weights(size: int | None, description: str, unit: str, default: tuple) -> Any:
    n = size or 1
    return quantity(default, description, unit, min_length=n,
                    **({"max_length": size} if size else {}))


SoftLimit = tuple[str, float, float]


def _soft_limits(value: Any) -> tuple[SoftLimit, ...]:
    """{state: [lower, upper]} (null or +-inf = unbounded side), or (state, lo, hi) triples,
    -> (state, lo, hi) triples in state order."""
    if value is None:
        return ()
    items = value.items() if isinstance(value, Mapping) else value
    out: dict[str, tuple[float, float]] = {}
    try:
        for entry in items:
            name, bounds = (entry[0], entry[1:]) if len(entry) == 3 else entry
            lo, hi = bounds
            out[str(name)] = (-math.inf if lo is None else float(lo),
                              math.inf if hi is None else float(hi))
    except (TypeError, ValueError):
        raise ValueError("soft_limits must map a state name to [lower, upper] (null = "
                         "unbounded)") from None
    for name, (lo, hi) in out.items():
        if name not in STATE_NAMES:
            raise ValueError(f"unknown state {name!r}; allowed: {', '.join(STATE_NAMES)}")
        if math.isnan(lo) or math.isnan(hi) or not lo < hi or (lo == -math.inf
                                                               and hi == math.inf):
            raise ValueError(f"soft_limits[{name!r}] needs lower < upper with at least one "
                             f"finite bound, got [{lo}, {hi}]")
    return tuple(sorted(((n, lo, hi) for n, (lo, hi) in out.items()),
                        key=lambda e: STATE_NAMES.index(e[0])))


class MpcSchema(Schema):
    """Settings of the linear MPC (quad_mpc.mpc.MpcController)."""

    Ts: PositiveReal = quantity(0.02, "sampling (control) period; must equal the linear "
                                "model's", "s", gt=0.0)
    N: Integer = quantity(30, "prediction horizon", "steps", ge=1, le=MAX_HORIZON)
    M: Integer = quantity(30, "control horizon, M <= N; inputs after the M-th move are held",
                          "steps", ge=1, le=MAX_HORIZON)
    output_weights: Annotated[tuple[NonNegativeReal, ...], _broadcast(1)] = _weights(
        None, "Wy, one per tracked output (x, y, z, psi); squared in the cost", "1/m, 1/rad",
        (2.0, 2.0, 10.0, 1.0))
    input_weights: Annotated[tuple[NonNegativeReal, ...], _broadcast(NU)] = _weights(
        NU, "Wu on u - u_ref (steady-state input plus thrust feed-forward)", "1/N, 1/(N m)",
        (0.0, 3.0, 3.0, 0.0))
    input_rate_weights: Annotated[tuple[NonNegativeReal, ...], _broadcast(NU)] = _weights(
        NU, "Wdu on each move u_i - u_(i-1)", "1/N, 1/(N m)", (1.0, 30.0, 30.0, 10.0))
    velocity_weights: Annotated[tuple[NonNegativeReal, ...], _broadcast(3)] = _weights(
        3, "Wv on the velocity error vel_i - vel_ref_i (world NED)", "s/m", (2.0, 2.0, 3.0))
    terminal_cost: Flag = quantity(True, "add the infinite-horizon (DARE) cost-to-go at x_N")
    motor_constraints: Flag = quantity(False, "also constrain every rotor 0 <= Omega_i^2 <= "
                                       "omega_max^2 through the inverse mixer")
    soft_limits: Annotated[tuple[SoftLimit, ...], BeforeValidator(_soft_limits)] = quantity(
        {"phi": (-0.5, 0.5), "theta": (-0.5, 0.5)},
        "soft state limits {state: [lower, upper]} (NED/FRD, SI; null = unbounded side)",
        "SI of the state", keys=list(STATE_NAMES))
    max_reference_distance: NonNegativeReal = quantity(
        5.0, "reference governor: previewed positions farther than this from the estimate "
        "are pulled onto this sphere; 0 = off", "m", ge=0.0)
    max_yaw_error: Real = quantity(1.0, "yaw governor: previewed yaw error clipped to +-this; "
                                   "0 = off", "rad", ge=0.0, le=math.pi)
    yaw_frame_threshold: Real = quantity(
        0.1, "heading frame re-centred when the yaw is more than this away; 0 = off (one "
        "linearization yaw, the paper)", "rad", ge=0.0, le=math.pi)
    soft_penalty: PositiveReal = quantity(100.0, "L1 penalty per unit of soft-limit violation "
                                          "per step", "1/unit", gt=0.0)
    eps_abs: PositiveReal = quantity(1e-4, "OSQP absolute tolerance", "1", gt=0.0)
    eps_rel: PositiveReal = quantity(1e-4, "OSQP relative tolerance", "1", gt=0.0)
    max_iter: Integer = quantity(4000, "OSQP iteration limit", "iterations", ge=1,
                                 le=10 ** 9)
    time_limit: PositiveReal = quantity(0.01, "OSQP wall-time limit per solve, < Ts (not used "
                                        "in lockstep runs)", "s", gt=0.0)
    polishing: Flag = quantity(False, "OSQP solution polishing")
    check_termination: Integer = quantity(5, "OSQP checks convergence every this many "
                                          "iterations", "iterations", ge=1, le=10 ** 6)
    adaptive_rho: Flag = quantity(True, "OSQP adaptive step size")
    rho: PositiveReal = quantity(0.1, "OSQP initial ADMM step size", "1", gt=0.0)
    scaling: Integer = quantity(1, "OSQP Ruiz equilibration iterations (0 = off)",
                                "iterations", ge=0, le=MAX_SCALING)
    fallback_steps: Integer = quantity(5, "after a failed solve, apply the previous plan for "
                                       "up to this many steps, then the LQR", "steps", ge=0,
                                       le=10 ** 6)
    model: Literal["hover", "ltv", "nmpc"] = quantity(
        "hover", "prediction model: the hover linearization (the paper's), the linear "
                 "time-varying MPC along the previous plan, or the nonlinear MPC (CasADi)")
    solver: Literal["osqp", "daqp"] = quantity(
        "daqp", "QP backend: DAQP on the QP condensed onto the moves (exact active set, "
                "N <= 200), or OSQP on the sparse QP (config/paper.yaml: its reproduced numbers)")

    @field_validator("output_weights")
    @classmethod
    def _one_output_weighted(cls, v: tuple) -> tuple:
        if max(v) <= 0.0:
            raise ValueError("at least one tracked output needs a weight > 0")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "MpcSchema":
        if self.M > self.N:
            raise ValueError(f"control horizon M = {self.M} must be <= prediction horizon "
                             f"N = {self.N}")
        for j in range(NU):
            if self.input_weights[j] == 0.0 and self.input_rate_weights[j] == 0.0:
                raise ValueError(f"input u{j + 1} needs input_weights > 0 or "
                                 "input_rate_weights > 0 (else the QP is not strictly convex "
                                 "in that input)")
        horizontal = sorted({name for name, _, _ in self.soft_limits}
                            & {"x", "y", "vx", "vy", "psi"})
        if self.yaw_frame_threshold > 0.0 and horizontal:
            raise ValueError(f"soft_limits on {horizontal} are per world axis and need "
                             "yaw_frame_threshold: 0 (the heading frame turns those axes)")
        if self.time_limit >= self.Ts:
            raise ValueError(f"time_limit = {self.time_limit} s must be < Ts = {self.Ts} s")
        return self


__all__ = ["MAX_HORIZON", "MAX_SCALING", "MpcSchema"]
