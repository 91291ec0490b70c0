"""The trajectory interface: :class:`Trajectory`, the samples it returns, and
:class:`SampledTrajectory`, a trajectory on a uniform time grid (what goes over the wire, and
what ``Trajectory.discretize`` returns: one module, as each of the two names the other).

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
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from quad_mpc.trajectories.grid import grid_times
from quad_mpc.trajectories.validation import (jsonable, readonly, real, times_array,
                                              unknown_keys)
from quad_sim.errors import ConfigError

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


class SampledTrajectory(Trajectory):
    """A trajectory given on a uniform time grid t_k = t0 + k dt, k = 0..n-1.

    Sampling at a grid time (within ``snap_tolerance`` = min(1 ns, 1e-6 dt)) returns row k of
    the stored arrays exactly (bit-identical). Between grid times position, velocity,
    acceleration and yaw are interpolated linearly (yaw along the shorter arc). Before t0 it
    holds row 0 and after t_(n-1) the last row, both with zero velocity, acceleration and yaw
    rate.

    Parameters
    ----------
    t0 : float
        Time of the first sample [s].
    dt : float
        Grid step [s], > 0.
    positions : array_like, shape (n, 3)
        NED positions [m], n >= 1.
    yaws : array_like, shape (n,)
        Yaw [rad].
    velocities : array_like, shape (n, 3), optional
        NED velocities [m/s]; None -> ``numpy.gradient`` of positions (2nd-order central
        differences inside, one-sided at the ends).
    accelerations : array_like, shape (n, 3), optional
        NED accelerations [m/s^2]; None -> ``numpy.gradient`` of the velocities.
    name : str
        Label (kept by ``to_spec``).

    Yaw rates are always ``numpy.gradient`` of the unwrapped yaws.
    """

    TYPE: ClassVar[str] = "sampled"

    def __init__(self, t0: float, dt: float, positions: Any, yaws: Any,
                 velocities: Any = None, accelerations: Any = None,
                 name: str = "sampled") -> None:
        self._t0 = real("t0", t0)
        self._dt = real("dt", dt, positive=True)
        pos = self._rows("positions", positions)
        n = pos.shape[0]
        yaw = self._column("yaws", yaws, n)
        vel = (self._rows("velocities", velocities, n) if velocities is not None
               else self._gradient(pos))
        acc = (self._rows("accelerations", accelerations, n) if accelerations is not None
               else self._gradient(vel))
        yaw_rate = self._gradient(np.unwrap(yaw))
        self._given = (velocities is not None, accelerations is not None)
        self._pos, self._vel, self._acc = readonly(pos), readonly(vel), readonly(acc)
        self._yaw, self._yaw_rate = readonly(yaw), readonly(yaw_rate)
        if not isinstance(name, str):
            raise ConfigError(f"name must be a string, got {name!r}")
        self._name = name
        self.snap_tolerance = min(1e-9, 1e-6 * self._dt)

    # ------------------------------------------------------------------ validation
    @staticmethod
    def _rows(label: str, value: Any, n: int | None = None) -> np.ndarray:
        try:
            a = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{label} must be an (n, 3) array of numbers") from None
        if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 1:
            raise ConfigError(f"{label} must have shape (n, 3) with n >= 1, got {a.shape}")
        if n is not None and a.shape[0] != n:
            raise ConfigError(f"{label} has {a.shape[0]} rows but positions have {n}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{label} must be finite (found NaN or inf)")
        return a

    @staticmethod
    def _column(label: str, value: Any, n: int) -> np.ndarray:
        try:
            a = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{label} must be an (n,) array of numbers") from None
        if a.shape != (n,):
            raise ConfigError(f"{label} must have shape ({n},) like positions, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{label} must be finite (found NaN or inf)")
        return a

    def _gradient(self, a: np.ndarray) -> np.ndarray:
        if a.shape[0] < 2:
            return np.zeros_like(a)
        return np.gradient(a, self._dt, axis=0)

    # ------------------------------------------------------------------ properties
    @property
    def t0(self) -> float:  # type: ignore[override]
        return self._t0

    @property
    def dt(self) -> float:
        """Grid step [s]."""
        return self._dt

    @property
    def duration(self) -> float:  # type: ignore[override]
        """(n - 1) dt [s]."""
        return (self._pos.shape[0] - 1) * self._dt

    @property
    def name(self) -> str:
        return self._name

    @property
    def times(self) -> np.ndarray:
        """Grid times t0 + k dt, shape (n,) [s] (same arithmetic as ``discretize``)."""
        return self._t0 + np.arange(self._pos.shape[0], dtype=float) * self._dt

    @property
    def positions(self) -> np.ndarray:
        """Stored positions, shape (n, 3) [m] (read-only)."""
        return self._pos

    @property
    def velocities(self) -> np.ndarray:
        """Stored or finite-difference velocities, shape (n, 3) [m/s] (read-only)."""
        return self._vel

    @property
    def accelerations(self) -> np.ndarray:
        """Stored or finite-difference accelerations, shape (n, 3) [m/s^2] (read-only)."""
        return self._acc

    @property
    def yaws(self) -> np.ndarray:
        """Stored yaws, shape (n,) [rad] (read-only)."""
        return self._yaw

    def __len__(self) -> int:
        return int(self._pos.shape[0])

    # ------------------------------------------------------------------ sampling
    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:  # pragma: no cover
        raise NotImplementedError("SampledTrajectory overrides sample_many")

    def grid_window(self, t: float, step: float, count: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Position, velocity, acceleration (count, 3) and yaw (count,) at ``t + i step``,
        i = 1..count, as read-only views of the stored rows; None when that is not certain.

        An MPC preview on the reference's own grid (``step`` a whole multiple of ``dt``): the
        same numbers as ``sample_many(t + step * arange(1, count + 1))``, which returns these
        very rows then, without its per-time snapping, gathers and copies. Returned only when
        every preview time is provably within the snap tolerance of its grid time, rounding of
        ``t + step i`` and of the grid times included, and inside the grid; otherwise None
        (call ``sample_many``, whose answer may then be interpolated or held).
        """
        dt = self._dt
        ratio, offset = step / dt, (t - self._t0) / dt
        if not (math.isfinite(ratio) and math.isfinite(offset)):   # e.g. dt = 5e-324
            return None
        m = round(ratio)
        k0 = round(offset)
        first, last = k0 + m, k0 + m * count
        if m < 1 or count < 1 or first < 0 or last > self._pos.shape[0] - 1:
            return None
        # Distance of each preview time from its grid time: that of t, plus i (step - m dt),
        # plus the rounding of t + step i and of t0 + k dt (a few ulps of the largest time).
        span = abs(t) + abs(self._t0) + (last + 1) * dt + count * step
        off = abs(t - (self._t0 + k0 * dt)) + count * abs(step - m * dt) + 8.0 * math.ulp(span)
        if not off <= self.snap_tolerance:
            return None
        rows = slice(first, last + 1, m)
        return self._pos[rows], self._vel[rows], self._acc[rows], self._yaw[rows]

    def sample_many(self, times: Sequence[float] | np.ndarray) -> TrajectorySamples:
        t = times_array(times)
        n, dt, t0 = self._pos.shape[0], self._dt, self._t0
        kr = (t - t0) / dt
        k_near = np.rint(kr)
        near = np.abs(t - (t0 + k_near * dt)) <= self.snap_tolerance
        if t.size and near.all() and k_near.min() >= 0 and k_near.max() <= n - 1:
            # The usual case (an MPC preview on the reference's own grid): every time is
            # on_grid below, so the samples are rows.
            k = k_near.astype(np.intp)
            return pack(self._pos[k], self._vel[k], self._acc[k], self._yaw[k],
                        self._yaw_rate[k])
        on_grid = near & (k_near >= 0) & (k_near <= n - 1)
        before = (t < t0) & ~on_grid
        after = (t > t0 + (n - 1) * dt) & ~on_grid
        between = ~(on_grid | before | after)

        pos = np.empty((t.size, 3))
        vel = np.zeros((t.size, 3))
        acc = np.zeros((t.size, 3))
        yaw = np.empty(t.size)
        yaw_rate = np.zeros(t.size)

        k = k_near[on_grid].astype(np.intp)
        pos[on_grid], vel[on_grid], acc[on_grid] = self._pos[k], self._vel[k], self._acc[k]
        yaw[on_grid], yaw_rate[on_grid] = self._yaw[k], self._yaw_rate[k]
        pos[before], yaw[before] = self._pos[0], self._yaw[0]
        pos[after], yaw[after] = self._pos[-1], self._yaw[-1]

        if np.any(between):
            i = np.clip(np.floor(kr[between]).astype(np.intp), 0, n - 2)
            s = np.clip((t[between] - (t0 + i * dt)) / dt, 0.0, 1.0)
            sc = s[:, None]
            pos[between] = self._pos[i] + sc * (self._pos[i + 1] - self._pos[i])
            vel[between] = self._vel[i] + sc * (self._vel[i + 1] - self._vel[i])
            acc[between] = self._acc[i] + sc * (self._acc[i + 1] - self._acc[i])
            dyaw = np.angle(np.exp(1j * (self._yaw[i + 1] - self._yaw[i])))
            yaw[between] = self._yaw[i] + s * dyaw
            yaw_rate[between] = self._yaw_rate[i] + s * (self._yaw_rate[i + 1]
                                                         - self._yaw_rate[i])
        return pack(pos, vel, acc, yaw, yaw_rate)

    # ------------------------------------------------------------------ spec
    def to_spec(self) -> dict[str, Any]:
        return {"type": self.TYPE, "t0": self._t0, "dt": self._dt, "name": self._name,
                "positions": self._pos.tolist(), "yaws": self._yaw.tolist(),
                "velocities": self._vel.tolist() if self._given[0] else None,
                "accelerations": self._acc.tolist() if self._given[1] else None}

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "SampledTrajectory":
        allowed = ["t0", "dt", "positions", "yaws", "velocities", "accelerations", "name"]
        unknown_keys('sampled', params, allowed)
        missing = [k for k in ("t0", "dt", "positions", "yaws") if k not in params]
        if missing:
            raise ConfigError(f"trajectory type 'sampled' lacks required key(s) {missing}")
        return cls(**dict(params))

