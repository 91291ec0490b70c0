"""Switching the published reference at run time: how long it is, and joining old and new.

A switch keeps the grid of the reference being replaced: rows before the switch time are the
old reference, the rest the new trajectory started at the switch time (its own time zero).
The reference node calls these; they hold no ROS state.
"""

from __future__ import annotations

import math

import numpy as np

from quad_mpc.trajectories.base import Trajectory
from quad_mpc.trajectories.grid import grid_size
from quad_mpc.trajectories.base import SampledTrajectory
from quad_sim.errors import ConfigError

MAX_SAMPLES = 1_000_000
"""Most samples in one published reference (56 MB as a ReferenceTrajectory message; e.g.
10000 s at 0.01 s)."""


def published_span(traj: Trajectory, duration: float, default_duration: float) -> float:
    """Seconds of ``traj`` to publish from its start [s].

    Parameters
    ----------
    traj : Trajectory
        The trajectory to publish.
    duration : float
        Requested span [s]; used if > 0.
    default_duration : float
        Span [s] for an unbounded ``traj`` when ``duration`` is 0.

    Returns
    -------
    float
        ``duration`` if > 0, else the trajectory's own duration, else ``default_duration``.
    """
    if duration > 0.0:
        return float(duration)
    if math.isfinite(traj.duration):
        return float(traj.duration)
    return float(default_duration)


def check_sample_count(n: int) -> None:
    """Refuse a reference of more than :data:`MAX_SAMPLES` samples (ConfigError)."""
    if n > MAX_SAMPLES:
        raise ConfigError(f"the reference would have {n} samples; at most {MAX_SAMPLES} are "
                          "allowed (raise sample_dt or lower duration)")


def sample_reference(traj: Trajectory, dt: float, span: float) -> SampledTrajectory:
    """``traj.discretize(dt, span)`` (grid step ``dt`` [s], ``span`` [s] from ``traj.t0`` as
    :func:`published_span` gives it), refused beyond :data:`MAX_SAMPLES` samples.
    """
    check_sample_count(grid_size(span, dt))
    return traj.discretize(dt, span)


def splice(old: SampledTrajectory, new: Trajectory, switch_time: float,
           span: float) -> SampledTrajectory:
    """The revision after a switch from ``old`` to ``new`` at trajectory time ``switch_time``.

    Same grid as ``old`` (t_k = old.t0 + k old.dt). Rows with t_k < ``switch_time`` are
    ``old`` sampled at t_k (its stored rows bit for bit; its end hold past its last sample),
    the other rows are ``new`` sampled at t_k - ``switch_time`` (the new trajectory's time
    zero is the switch time). The grid ends at the first t_k >= switch_time + new.t0 + span
    and holds at least one row of ``new``.

    Parameters
    ----------
    old : SampledTrajectory
        The revision being replaced.
    new : Trajectory
        The trajectory taking over.
    switch_time : float
        Trajectory time of the switch [s].
    span : float
        Seconds of ``new`` to cover from its start [s] (see :func:`published_span`).

    Returns
    -------
    SampledTrajectory
        Named like ``new``, velocities given (old rows: stored ones; new rows: analytic).

    Raises
    ------
    ConfigError
        The joined grid would exceed :data:`MAX_SAMPLES` samples.
    """
    t0, dt = old.t0, old.dt
    end = switch_time + new.t0 + span
    n_end = grid_size(end - t0, dt)
    n_switch = max(0, int(math.ceil((switch_time - t0) / dt)) + 1)   # upper bound, refined
    n = max(n_end, n_switch + 1, 1)
    check_sample_count(n)
    times = t0 + np.arange(n, dtype=float) * dt       # same arithmetic as SampledTrajectory
    k = int(np.count_nonzero(times < switch_time))    # times increase: the first k are old
    a = old.sample_many(times[:k])
    b = new.sample_many(times[k:] - switch_time)
    return SampledTrajectory(t0, dt, np.vstack([a.position, b.position]),
                             np.concatenate([a.yaw, b.yaw]),
                             np.vstack([a.velocity, b.velocity]), name=new.name)
