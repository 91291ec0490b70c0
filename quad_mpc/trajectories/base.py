"""The trajectory interface: :class:`Trajectory` and the samples it returns.

``sample(t)`` returns the reference position, velocity, acceleration, yaw and yaw rate at time
``t``; ``sample_many(times)`` does the same vectorized. World frame NED (z down), SI units, yaw
in rad.

Time convention (all types): the trajectory starts at ``t0``. For ``t`` before its start it
holds the start point with zero velocity/acceleration/yaw rate, and after its end
(``t0 + duration``, finite durations only) it holds the end point likewise.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Mapping, Sequence

import numpy as np

from quad_mpc.trajectories.grid import grid_times
from quad_mpc.trajectories.validation import (jsonable, readonly, real, times_array,
                                              unknown_keys)
from quad_sim.errors import ConfigError

if TYPE_CHECKING:
    from quad_mpc.trajectories.sampled import SampledTrajectory


@dataclass(frozen=True, eq=False)
class TrajectorySample:
    """The reference at one time.

    Attributes
    ----------
    position : ndarray, shape (3,)
        NED position [m].
    velocity : ndarray, shape (3,)
        NED velocity [m/s].
    acceleration : ndarray, shape (3,)
        NED acceleration [m/s^2].
    yaw : float
        Yaw angle psi [rad].
    yaw_rate : float
        d(psi)/dt [rad/s].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float
    yaw_rate: float


@dataclass(frozen=True, eq=False)
class TrajectorySamples:
    """The reference at n times (vectorized :class:`TrajectorySample`).

    Attributes
    ----------
    position, velocity, acceleration : ndarray, shape (n, 3)
        NED position [m], velocity [m/s], acceleration [m/s^2].
    yaw, yaw_rate : ndarray, shape (n,)
        Yaw [rad] and its time derivative [rad/s].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray

    def __len__(self) -> int:
        return int(self.yaw.shape[0])

    def __getitem__(self, k: int) -> TrajectorySample:
        """Row ``k`` as a :class:`TrajectorySample` (same numbers, copied)."""
        return TrajectorySample(
            position=readonly(self.position[k].copy()),
            velocity=readonly(self.velocity[k].copy()),
            acceleration=readonly(self.acceleration[k].copy()),
            yaw=float(self.yaw[k]), yaw_rate=float(self.yaw_rate[k]))

    def state_reference(self) -> np.ndarray:
        """Reference in the 12-state layout (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r).

        Roll, pitch and p, q are 0; r is set to the yaw rate, which equals d(psi)/dt only at
        level attitude (good enough as a reference).

        Returns
        -------
        ndarray, shape (n, 12)
        """
        n = len(self)
        x = np.zeros((n, 12))
        x[:, 0:3] = self.position
        x[:, 3:6] = self.velocity
        x[:, 8] = self.yaw
        x[:, 11] = self.yaw_rate
        return x


def pack(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, yaw: np.ndarray,
         yaw_rate: np.ndarray) -> TrajectorySamples:
    """Freeze fresh arrays, (n, 3) x 3 and (n,) x 2, into :class:`TrajectorySamples`."""
    return TrajectorySamples(readonly(pos), readonly(vel), readonly(acc), readonly(yaw),
                             readonly(yaw_rate))


class Trajectory(abc.ABC):
    """Common interface of every reference trajectory.

    Subclasses provide ``t0`` [s] (start time), ``duration`` [s] (time from ``t0`` to the end,
    ``math.inf`` if unbounded) and ``_evaluate``; the base class implements the hold-before-start
    and hold-after-end rules, ``sample``, ``discretize`` and ``to_spec``.
    """

    TYPE: ClassVar[str] = ""
    t0: float
    duration: float

    # ------------------------------------------------------------------ interface
    @property
    def name(self) -> str:
        """Short human-readable name (the spec type by default)."""
        return self.TYPE

    @property
    def period(self) -> float | None:
        """Natural period [s] of the horizontal motion, or None if there is none."""
        return None

    def sample(self, t: float) -> TrajectorySample:
        """Reference at time ``t`` [s] (any finite time; see the module docstring for holds)."""
        tt = real("t", t)
        return self.sample_many(np.array([tt]))[0]

    def sample_many(self, times: Sequence[float] | np.ndarray) -> TrajectorySamples:
        """Reference at the times ``times`` (n,) [s], vectorized.

        ``sample(t)`` and ``sample_many([t])[0]`` return identical numbers.
        """
        t = times_array(times)
        lo, hi = self._window()
        tau = t - self.t0
        inside = (tau >= lo) & (tau <= hi)
        pos, vel, acc, yaw, yaw_rate = self._evaluate(np.clip(tau, lo, hi))
        if not np.all(inside):
            out = ~inside
            vel[out] = 0.0
            acc[out] = 0.0
            yaw_rate[out] = 0.0
        return pack(pos, vel, acc, yaw, yaw_rate)

    def discretize(self, dt: float, duration: float | None = None) -> SampledTrajectory:
        """Sample at the grid t0 + k dt, k = 0..n-1, covering [t0, t0 + duration].

        Parameters
        ----------
        dt : float
            Grid step [s], > 0.
        duration : float, optional
            Span to cover [s]; defaults to ``self.duration``, and is required when that is
            infinite. The last grid time is the first one >= t0 + duration.

        Returns
        -------
        SampledTrajectory
            Positions, yaws and the analytic velocities on the grid (accelerations and yaw
            rates are then finite differences, exactly as on the receiving end of a message).
        """
        # Local import: SampledTrajectory is itself a Trajectory, defined on top of this module.
        from quad_mpc.trajectories.sampled import SampledTrajectory

        dt = real("dt", dt, positive=True)
        s = self.sample_many(grid_times(self.t0, dt, self.span(duration)))
        return SampledTrajectory(self.t0, dt, s.position, s.yaw, s.velocity, name=self.name)

    def span(self, duration: float | None = None) -> float:
        """Time to cover from ``t0`` [s]: ``duration`` if given, else the trajectory's own.

        Raises
        ------
        ConfigError
            ``duration`` is None and the trajectory is unbounded, or ``duration`` < 0.
        """
        if duration is None:
            if math.isinf(self.duration):
                raise ConfigError(f"trajectory {self.name!r} has an infinite duration; give an "
                                  "explicit duration to discretize/check it")
            return self.duration
        return real("duration", duration, nonneg=True)

    def to_spec(self) -> dict[str, Any]:
        """The mapping that :func:`make_trajectory` turns back into an equal trajectory."""
        spec: dict[str, Any] = {"type": self.TYPE}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec[f.name] = jsonable(getattr(self, f.name))
        return spec

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> Trajectory:
        """Build from a spec without its ``type`` key; unknown keys are a ConfigError."""
        fields = dataclasses.fields(cls)  # type: ignore[arg-type]
        unknown_keys(cls.TYPE, params, [f.name for f in fields])
        return cls(**dict(params))

    # ------------------------------------------------------------------ for subclasses
    def _window(self) -> tuple[float, float]:
        """Active interval of tau = t - t0: hold the value at its ends outside it."""
        return 0.0, self.duration

    @abc.abstractmethod
    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        """Position, velocity, acceleration (n, 3), yaw and yaw rate (n,) at tau = t - t0.

        ``tau`` is already clipped to the active window; return fresh (writable) arrays.
        """
