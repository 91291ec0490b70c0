"""The uniform time grid of sampled references: how many points, at which times, how long.

One place for this arithmetic, so the in-process loop, the reference node and a splice
produce the same grid to the bit.
"""

from __future__ import annotations

import math

import numpy as np

from quad_sim.errors import ConfigError

MAX_GRID_POINTS = 10_000_000
"""Upper bound on the number of grid points of ``discretize``/``check_limits`` (memory guard)."""


def grid_size(span: float, dt: float) -> int:
    """Number of grid points t0 + k dt, k = 0..n-1, whose last one is >= t0 + ``span``.

    The 1e-9 slack keeps a span that is a whole number of steps up to rounding (10.0 s at
    0.1 s) from getting one more point.

    Parameters
    ----------
    span : float
        Time the grid covers from its first point [s], >= 0.
    dt : float
        Grid step [s], > 0.

    Returns
    -------
    int
        n = ceil(span / dt - 1e-9) + 1.
    """
    return int(math.ceil(span / dt - 1e-9)) + 1


def grid_times(t0: float, dt: float, span: float) -> np.ndarray:
    """Grid times t0 + k dt, k = 0..n-1, n = :func:`grid_size` (no accumulated drift).

    Returns
    -------
    ndarray, shape (n,)
        Times [s].

    Raises
    ------
    ConfigError
        More than :data:`MAX_GRID_POINTS` points.
    """
    n = grid_size(span, dt)
    if n > MAX_GRID_POINTS:
        raise ConfigError(f"duration {span} s at dt {dt} s needs {n} grid points; "
                          f"at most {MAX_GRID_POINTS} are allowed")
    return t0 + np.arange(n, dtype=float) * dt


def reference_duration(run_duration: float, horizon_steps: int, control_period: float) -> float:
    """Time a run's sampled reference covers: the run plus N + 2 control periods [s].

    The controller samples N steps ahead of each control instant and the last instant may lie
    up to one period past ``run_duration`` (the step count is rounded up), so the reference
    reaches beyond every time the run can sample, with one step of margin.

    Parameters
    ----------
    run_duration : float
        Duration of the run [s].
    horizon_steps : int
        Prediction horizon N [steps].
    control_period : float
        Control period Ts [s].
    """
    return run_duration + (horizon_steps + 2) * control_period
