"""Checking a trajectory's velocity and acceleration against vehicle limits."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from quad_mpc.trajectories.base import Trajectory
from quad_mpc.trajectories.grid import grid_times
from quad_mpc.trajectories.validation import real, vector
from quad_sim.errors import ConfigError


@dataclass(frozen=True)
class LimitViolation:
    """One quantity/axis of a trajectory that exceeds a vehicle limit.

    Attributes
    ----------
    quantity : str
        "velocity" [m/s] or "acceleration" [m/s^2].
    axis : str
        "norm" (Euclidean norm, scalar limit) or "x", "y", "z" (per-axis limit on |.|).
    limit : float
        The limit that was exceeded.
    max_value : float
        Largest value found.
    t_max : float
        Time of ``max_value`` [s].
    t_first : float
        First grid time above the limit [s].
    fraction : float
        Fraction of grid samples above the limit.
    """

    quantity: str
    axis: str
    limit: float
    max_value: float
    t_max: float
    t_first: float
    fraction: float

    def __str__(self) -> str:
        unit = "m/s" if self.quantity == "velocity" else "m/s^2"
        return (f"{self.quantity} {self.axis} reaches {self.max_value:.4g} {unit} at "
                f"t={self.t_max:.4g} s (limit {self.limit:.4g}; first above at "
                f"t={self.t_first:.4g} s, {100 * self.fraction:.3g} % of samples)")


def _limit_arg(name: str, value: Any) -> np.ndarray | float | None:
    if value is None:
        return None
    if np.ndim(value) == 0:
        return real(name, value, positive=True, allow_inf=True)
    vec = np.array(vector(name, value, 3))
    if np.any(vec <= 0.0):
        raise ConfigError(f"{name} entries must be > 0, got {list(vec)}")
    return vec


def check_limits(traj: Trajectory, v_max: float | Sequence[float] | None,
                 a_max: float | Sequence[float] | None, dt: float, mode: str = "warn",
                 duration: float | None = None) -> list[LimitViolation]:
    """Check a trajectory's velocity and acceleration against vehicle limits on a time grid.

    The trajectory is sampled at t0 + k dt covering [t0, t0 + duration] (same grid as
    ``discretize``). A scalar limit applies to the Euclidean norm, a 3-vector to |component|
    per NED axis; None skips that check.

    Parameters
    ----------
    traj : Trajectory
    v_max : float or (3,) or None
        Speed limit [m/s].
    a_max : float or (3,) or None
        Acceleration limit [m/s^2] (of the reference, gravity not included).
    dt : float
        Check grid step [s].
    mode : {"warn", "refuse"}
        "warn" returns the violations (the caller logs them); "refuse" raises ConfigError
        listing them if there are any.
    duration : float, optional
        Span to check [s]; required for infinite trajectories.

    Returns
    -------
    list of LimitViolation
        Empty if every sample is within the limits.
    """
    if mode not in ("warn", "refuse"):
        raise ConfigError(f"check_limits mode must be 'warn' or 'refuse', got {mode!r}")
    dt = real("dt", dt, positive=True)
    vlim, alim = _limit_arg("v_max", v_max), _limit_arg("a_max", a_max)
    t = grid_times(traj.t0, dt, traj.span(duration))
    s = traj.sample_many(t)
    out: list[LimitViolation] = []
    for quantity, data, lim in (("velocity", s.velocity, vlim), ("acceleration",
                                                                 s.acceleration, alim)):
        if lim is None:
            continue
        if np.ndim(lim) == 0:
            checks = [("norm", np.linalg.norm(data, axis=1), float(lim))]
        else:
            checks = [(ax, np.abs(data[:, i]), float(lim[i])) for i, ax in enumerate("xyz")]
        for axis, values, limit in checks:
            # A relative 1e-9 margin so a trajectory exactly at its limit is not flagged by
            # rounding (e.g. R w = 0.1 computed as 0.10000000000000002).
            above = values > limit * (1.0 + 1e-9)
            if np.any(above):
                k = int(np.argmax(values))
                out.append(LimitViolation(quantity, axis, limit, float(values[k]), float(t[k]),
                                          float(t[int(np.argmax(above))]),
                                          float(np.mean(above))))
    if out and mode == "refuse":
        raise ConfigError(f"trajectory {traj.name!r} exceeds the vehicle limits: "
                          + "; ".join(str(v) for v in out))
    return out
