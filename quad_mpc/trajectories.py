"""Reference trajectories (ROS-free): the paper's section 4 references and more.

Every trajectory is a :class:`Trajectory`: ``sample(t)`` returns the reference position,
velocity, acceleration, yaw and yaw rate at time ``t`` (analytic derivatives where they exist),
``sample_many(times)`` does the same vectorized. World frame NED (z down), SI units, yaw in rad.

Time convention (all types): the trajectory starts at ``t0``. For ``t`` before its start it
holds the start point with zero velocity/acceleration/yaw rate, and after its end
(``t0 + duration``, finite durations only) it holds the end point likewise.

:class:`SampledTrajectory` is a trajectory on a uniform time grid (what goes over the wire);
``Trajectory.discretize(dt)`` builds one from any trajectory, and sampling it at a grid time
returns the stored numbers bit for bit. ``make_trajectory(spec)`` builds any trajectory from a
plain mapping (scenario YAML) and accepts what ``to_spec()`` returns. See docs/trajectories.md.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline

from quad_sim.errors import ConfigError

__all__ = [
    "TrajectorySample", "TrajectorySamples", "Trajectory", "Circle", "Helix", "ComplexHelix",
    "Setpoint", "Hover", "SetpointSequence", "FigureEight", "Lissajous", "Waypoints",
    "SampledTrajectory", "LimitViolation", "make_trajectory", "load_waypoints_file",
    "check_limits", "TRAJECTORY_TYPES",
]

MAX_GRID_POINTS = 10_000_000
"""Upper bound on the number of grid points of ``discretize``/``check_limits`` (memory guard)."""


# ============================================================================ validation helpers
def _float(name: str, value: Any, *, positive: bool = False, nonneg: bool = False,
           allow_inf: bool = False) -> float:
    """Validate one real number; ``allow_inf`` admits +inf only."""
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got a bool ({value!r})")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        allowed = "finite or +inf" if allow_inf else "finite"
        raise ConfigError(f"{name} must be {allowed}, got {value!r}")
    if positive and not v > 0.0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")
    if nonneg and not v >= 0.0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")
    return v


def _vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    """Validate a sequence of ``length`` finite numbers."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ConfigError(f"{name} must be a sequence of {length} numbers, got {value!r}")
    if len(value) != length:
        raise ConfigError(f"{name} must have {length} elements, got {len(value)} ({value!r})")
    return tuple(_float(f"{name}[{i}]", v) for i, v in enumerate(value))


def _duration(name: str, value: Any) -> float:
    """A duration > 0; None or +inf mean 'unbounded' (returned as math.inf)."""
    if value is None:
        return math.inf
    return _float(name, value, positive=True, allow_inf=True)


def _times_array(times: Any) -> np.ndarray:
    """Validate a 1-D array of finite sample times [s]."""
    try:
        t = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"times must be a 1-D array of numbers, got {times!r}") from None
    if t.ndim != 1:
        raise ConfigError(f"times must be 1-D (n,), got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ConfigError("times must be finite (found NaN or inf)")
    return t


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _jsonable(value: Any) -> Any:
    """Tuples -> lists (recursively) and +inf -> None, so specs are YAML/JSON friendly."""
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and math.isinf(value):
        return None
    return value


# ============================================================================ samples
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
            position=_readonly(self.position[k].copy()),
            velocity=_readonly(self.velocity[k].copy()),
            acceleration=_readonly(self.acceleration[k].copy()),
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


def _pack(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, yaw: np.ndarray,
          yaw_rate: np.ndarray) -> TrajectorySamples:
    return TrajectorySamples(_readonly(pos), _readonly(vel), _readonly(acc), _readonly(yaw),
                             _readonly(yaw_rate))


def _grid(t0: float, dt: float, duration: float) -> np.ndarray:
    """Grid times t0 + k dt, k = 0..n-1, with the last one >= t0 + duration (no drift)."""
    n = int(math.ceil(duration / dt - 1e-9)) + 1
    if n > MAX_GRID_POINTS:
        raise ConfigError(f"duration {duration} s at dt {dt} s needs {n} grid points; "
                          f"at most {MAX_GRID_POINTS} are allowed")
    return t0 + np.arange(n, dtype=float) * dt


# ============================================================================ base class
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
        tt = _float("t", t)
        return self.sample_many(np.array([tt]))[0]

    def sample_many(self, times: Sequence[float] | np.ndarray) -> TrajectorySamples:
        """Reference at the times ``times`` (n,) [s], vectorized.

        ``sample(t)`` and ``sample_many([t])[0]`` return identical numbers.
        """
        t = _times_array(times)
        lo, hi = self._window()
        tau = t - self.t0
        inside = (tau >= lo) & (tau <= hi)
        pos, vel, acc, yaw, yaw_rate = self._evaluate(np.clip(tau, lo, hi))
        if not np.all(inside):
            out = ~inside
            vel[out] = 0.0
            acc[out] = 0.0
            yaw_rate[out] = 0.0
        return _pack(pos, vel, acc, yaw, yaw_rate)

    def discretize(self, dt: float, duration: float | None = None) -> "SampledTrajectory":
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
        dt = _float("dt", dt, positive=True)
        span = self._span(duration)
        s = self.sample_many(_grid(self.t0, dt, span))
        return SampledTrajectory(self.t0, dt, s.position, s.yaw, s.velocity, name=self.name)

    def to_spec(self) -> dict[str, Any]:
        """The mapping that :func:`make_trajectory` turns back into an equal trajectory."""
        spec: dict[str, Any] = {"type": self.TYPE}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec[f.name] = _jsonable(getattr(self, f.name))
        return spec

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "Trajectory":
        """Build from a spec without its ``type`` key; unknown keys are a ConfigError."""
        allowed = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} for trajectory type {cls.TYPE!r}; "
                              f"allowed: {allowed + ['type']}")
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

    def _span(self, duration: float | None) -> float:
        if duration is None:
            if math.isinf(self.duration):
                raise ConfigError(f"trajectory {self.name!r} has an infinite duration; give an "
                                  "explicit duration to discretize/check it")
            return self.duration
        return _float("duration", duration, nonneg=True)


# ============================================================================ analytic types
@dataclass(frozen=True)
class _Analytic(Trajectory):
    """Fields shared by the analytic trajectories: start, duration, constant yaw."""

    t0: float = 0.0
    duration: float = math.inf
    yaw: float = 0.0

    def __post_init__(self) -> None:
        self._put("t0", _float("t0", self.t0))
        self._put("duration", _duration("duration", self.duration))
        self._put("yaw", _float("yaw", self.yaw))

    def _put(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def _yaw(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        return np.full(n, self.yaw), np.zeros(n)


def _period(omega: float) -> float | None:
    return 2.0 * math.pi / abs(omega) if omega != 0.0 else None


@dataclass(frozen=True)
class Circle(_Analytic):
    """Horizontal circle at constant altitude (paper section 4 with the defaults).

    x = cx + R sin(w tau + phase), y = cy + R cos(w tau + phase), z = -altitude,
    tau = t - t0. Defaults give the paper's x = sin(0.1 t), y = cos(0.1 t), z = -4.

    Attributes
    ----------
    radius : float
        R [m], >= 0.
    omega : float
        Angular rate w [rad/s] (sign sets the direction).
    center : tuple of 2 float
        (cx, cy) [m].
    altitude : float
        Height above the origin [m] (z = -altitude in NED).
    phase : float
        Phase offset [rad].
    """

    TYPE: ClassVar[str] = "circle"
    radius: float = 1.0
    omega: float = 0.1
    center: tuple[float, float] = (0.0, 0.0)
    altitude: float = 4.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._put("radius", _float("radius", self.radius, nonneg=True))
        self._put("omega", _float("omega", self.omega))
        self._put("center", _vector("center", self.center, 2))
        self._put("altitude", _float("altitude", self.altitude))
        self._put("phase", _float("phase", self.phase))

    @property
    def period(self) -> float | None:
        return _period(self.omega)

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        r, w = self.radius, self.omega
        th = w * tau + self.phase
        s, c = np.sin(th), np.cos(th)
        z = np.zeros_like(tau)
        pos = np.column_stack([self.center[0] + r * s, self.center[1] + r * c,
                               np.full_like(tau, -self.altitude)])
        vel = np.column_stack([r * w * c, -r * w * s, z])
        acc = np.column_stack([-r * w * w * s, -r * w * w * c, z])
        return (pos, vel, acc) + self._yaw(tau.size)


@dataclass(frozen=True)
class Helix(_Analytic):
    """Circle in x-y while climbing at a constant rate (paper section 4 with the defaults).

    x = cx + R sin(w tau + phase), y = cy + R cos(w tau + phase),
    z = -(altitude + climb_rate tau). Defaults: x = sin(0.1 t), y = cos(0.1 t), z = -0.3 t.

    Attributes
    ----------
    radius, omega, center, phase
        As for :class:`Circle`.
    altitude : float
        Height at tau = 0 [m].
    climb_rate : float
        Vertical speed upward [m/s] (negative descends).
    """

    TYPE: ClassVar[str] = "helix"
    radius: float = 1.0
    omega: float = 0.1
    center: tuple[float, float] = (0.0, 0.0)
    altitude: float = 0.0
    climb_rate: float = 0.3
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._put("radius", _float("radius", self.radius, nonneg=True))
        self._put("omega", _float("omega", self.omega))
        self._put("center", _vector("center", self.center, 2))
        self._put("altitude", _float("altitude", self.altitude))
        self._put("climb_rate", _float("climb_rate", self.climb_rate))
        self._put("phase", _float("phase", self.phase))

    @property
    def period(self) -> float | None:
        return _period(self.omega)

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        r, w = self.radius, self.omega
        th = w * tau + self.phase
        s, c = np.sin(th), np.cos(th)
        z = np.zeros_like(tau)
        pos = np.column_stack([self.center[0] + r * s, self.center[1] + r * c,
                               -(self.altitude + self.climb_rate * tau)])
        vel = np.column_stack([r * w * c, -r * w * s, np.full_like(tau, -self.climb_rate)])
        acc = np.column_stack([-r * w * w * s, -r * w * w * c, z])
        return (pos, vel, acc) + self._yaw(tau.size)


@dataclass(frozen=True)
class ComplexHelix(_Analytic):
    """The paper's 'complex helix' (section 4 with the defaults).

    With a = w tau + phase: x = cx + R (cos a - cos^3 a), y = cy + R (sin a - sin^3 a),
    z = -(altitude + climb_rate tau). Defaults: x = cos(0.05 t) - cos^3(0.05 t),
    y = sin(0.05 t) - sin^3(0.05 t), z = -0.3 t. Period 2 pi / w.

    Attributes
    ----------
    radius : float
        Scale R [m], >= 0 (the curve's x-y extent is +-0.385 R).
    omega, center, altitude, climb_rate, phase
        As for :class:`Helix` (default omega 0.05 rad/s).
    """

    TYPE: ClassVar[str] = "complex_helix"
    radius: float = 1.0
    omega: float = 0.05
    center: tuple[float, float] = (0.0, 0.0)
    altitude: float = 0.0
    climb_rate: float = 0.3
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._put("radius", _float("radius", self.radius, nonneg=True))
        self._put("omega", _float("omega", self.omega))
        self._put("center", _vector("center", self.center, 2))
        self._put("altitude", _float("altitude", self.altitude))
        self._put("climb_rate", _float("climb_rate", self.climb_rate))
        self._put("phase", _float("phase", self.phase))

    @property
    def period(self) -> float | None:
        return _period(self.omega)

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        r, w = self.radius, self.omega
        a = w * tau + self.phase
        s, c = np.sin(a), np.cos(a)
        # d/da and d2/da2 of (cos a - cos^3 a) and (sin a - sin^3 a).
        dx, ddx = s * (3.0 * c * c - 1.0), 3.0 * c ** 3 - c - 6.0 * c * s * s
        dy, ddy = c * (1.0 - 3.0 * s * s), 3.0 * s ** 3 - s - 6.0 * s * c * c
        pos = np.column_stack([self.center[0] + r * (c - c ** 3),
                               self.center[1] + r * (s - s ** 3),
                               -(self.altitude + self.climb_rate * tau)])
        vel = np.column_stack([r * w * dx, r * w * dy, np.full_like(tau, -self.climb_rate)])
        acc = np.column_stack([r * w * w * ddx, r * w * w * ddy, np.zeros_like(tau)])
        return (pos, vel, acc) + self._yaw(tau.size)


@dataclass(frozen=True)
class Setpoint(_Analytic):
    """Constant position/yaw reference: the step of the paper's Figure 3 by default.

    Attributes
    ----------
    position : tuple of 3 float
        NED position [m]; default (3, 2, -5) as in the paper.
    """

    TYPE: ClassVar[str] = "setpoint"
    position: tuple[float, float, float] = (3.0, 2.0, -5.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._put("position", _vector("position", self.position, 3))

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        n = tau.size
        pos = np.tile(np.asarray(self.position, dtype=float), (n, 1))
        return (pos, np.zeros((n, 3)), np.zeros((n, 3))) + self._yaw(n)


@dataclass(frozen=True)
class Hover(Setpoint):
    """Hold one position (default the origin, i.e. the default initial state) and yaw.

    Same as :class:`Setpoint` with another default position.

    Attributes
    ----------
    position : tuple of 3 float
        NED position [m]; default (0, 0, 0).
    """

    TYPE: ClassVar[str] = "hover"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FigureEight(_Analytic):
    """Lemniscate of Gerono (figure eight, long axis along x) at constant altitude.

    With th = w tau + phase: x = cx + A sin(th), y = cy + A sin(th) cos(th) = cy + A/2 sin(2 th),
    z = -altitude. Period 2 pi / w; extent +-A in x and +-A/2 in y.

    Attributes
    ----------
    size : float
        A [m], >= 0.
    omega : float
        Rate w [rad/s].
    center, altitude, phase
        As for :class:`Circle`.
    """

    TYPE: ClassVar[str] = "figure_eight"
    size: float = 1.0
    omega: float = 0.1
    center: tuple[float, float] = (0.0, 0.0)
    altitude: float = 4.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._put("size", _float("size", self.size, nonneg=True))
        self._put("omega", _float("omega", self.omega))
        self._put("center", _vector("center", self.center, 2))
        self._put("altitude", _float("altitude", self.altitude))
        self._put("phase", _float("phase", self.phase))

    @property
    def period(self) -> float | None:
        return _period(self.omega)

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        a, w = self.size, self.omega
        th = w * tau + self.phase
        s, c = np.sin(th), np.cos(th)
        s2, c2 = np.sin(2.0 * th), np.cos(2.0 * th)
        z = np.zeros_like(tau)
        pos = np.column_stack([self.center[0] + a * s, self.center[1] + 0.5 * a * s2,
                               np.full_like(tau, -self.altitude)])
        vel = np.column_stack([a * w * c, a * w * c2, z])
        acc = np.column_stack([-a * w * w * s, -2.0 * a * w * w * s2, z])
        return (pos, vel, acc) + self._yaw(tau.size)


@dataclass(frozen=True)
class Lissajous(_Analytic):
    """3-D Lissajous curve: one sinusoid per axis.

    x = cx + Ax sin(wx tau + px), y = cy + Ay sin(wy tau + py),
    z = -(altitude + Az sin(wz tau + pz)).

    Attributes
    ----------
    amplitude : tuple of 3 float
        (Ax, Ay, Az) [m], each >= 0 (Az is upward).
    omega : tuple of 3 float
        (wx, wy, wz) [rad/s].
    phase : tuple of 3 float
        (px, py, pz) [rad].
    center, altitude
        As for :class:`Circle`.
    """

    TYPE: ClassVar[str] = "lissajous"
    amplitude: tuple[float, float, float] = (1.0, 1.0, 0.0)
    omega: tuple[float, float, float] = (0.1, 0.15, 0.0)
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    center: tuple[float, float] = (0.0, 0.0)
    altitude: float = 4.0

    def __post_init__(self) -> None:
        super().__post_init__()
        amp = _vector("amplitude", self.amplitude, 3)
        for i, a in enumerate(amp):
            if a < 0.0:
                raise ConfigError(f"amplitude[{i}] must be >= 0, got {a}")
        self._put("amplitude", amp)
        self._put("omega", _vector("omega", self.omega, 3))
        self._put("phase", _vector("phase", self.phase, 3))
        self._put("center", _vector("center", self.center, 2))
        self._put("altitude", _float("altitude", self.altitude))

    @property
    def period(self) -> float | None:
        """Common period of the moving axes if their rates are commensurate, else None."""
        rates = [abs(w) for a, w in zip(self.amplitude, self.omega) if a > 0.0 and w != 0.0]
        if not rates:
            return None
        ref = rates[0]
        lcm = 1
        for w in rates:
            frac = Fraction(w / ref).limit_denominator(1000)
            if abs(float(frac) - w / ref) > 1e-9:
                return None
            lcm = lcm * frac.denominator // math.gcd(lcm, frac.denominator)
        return 2.0 * math.pi * lcm / ref

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        amp = np.asarray(self.amplitude)
        w = np.asarray(self.omega)
        th = tau[:, None] * w + np.asarray(self.phase)
        s, c = np.sin(th), np.cos(th)
        pos = amp * s
        vel = amp * w * c
        acc = -amp * w * w * s
        pos[:, 0] += self.center[0]
        pos[:, 1] += self.center[1]
        # z axis: the sinusoid is upward, so flip its sign in NED.
        pos[:, 2] = -(self.altitude + pos[:, 2])
        vel[:, 2] = -vel[:, 2]
        acc[:, 2] = -acc[:, 2]
        return (pos, vel, acc) + self._yaw(tau.size)


# ============================================================================ point lists
def _point_list(kind: str, entries: Any) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...],
                                                  tuple[float, ...] | None]:
    """Parse [{"t": .., "position": [..], "yaw": ..}, ...] into (times, positions, yaws)."""
    if isinstance(entries, (str, bytes, Mapping)) or not isinstance(entries, Sequence):
        raise ConfigError(f"{kind} must be a list of mappings with keys t, position[, yaw]; "
                          f"got {type(entries).__name__}")
    if len(entries) == 0:
        raise ConfigError(f"{kind} must not be empty")
    times, positions, yaws = [], [], []
    for i, e in enumerate(entries):
        if not isinstance(e, Mapping):
            raise ConfigError(f"{kind}[{i}] must be a mapping with keys t, position[, yaw]; "
                              f"got {e!r}")
        unknown = sorted(set(e) - {"t", "position", "yaw"})
        if unknown:
            raise ConfigError(f"{kind}[{i}] has unknown key(s) {unknown}; allowed: "
                              "['t', 'position', 'yaw']")
        for key in ("t", "position"):
            if key not in e:
                raise ConfigError(f"{kind}[{i}] lacks the required key {key!r}")
        times.append(_float(f"{kind}[{i}].t", e["t"]))
        positions.append(_vector(f"{kind}[{i}].position", e["position"], 3))
        yaws.append(_float(f"{kind}[{i}].yaw", e["yaw"]) if "yaw" in e else None)
    given = [y is not None for y in yaws]
    if any(given) and not all(given):
        missing = [i for i, g in enumerate(given) if not g]
        raise ConfigError(f"{kind}: give a yaw for every entry or for none; entries {missing} "
                          "lack one")
    return tuple(times), tuple(positions), (tuple(yaws) if all(given) else None)


def _check_times(kind: str, times: Sequence[float]) -> None:
    if times[0] < 0.0:
        raise ConfigError(f"{kind} times are relative to t0 and must be >= 0; the first is "
                          f"{times[0]}")
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ConfigError(f"{kind} times must be strictly increasing; entry {i} has "
                              f"t={times[i]} <= previous t={times[i - 1]}")


@dataclass(frozen=True)
class _PointList(Trajectory):
    """Shared fields of the time-stamped point lists (times relative to t0)."""

    times: tuple[float, ...] = (0.0,)
    positions: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, -1.0),)
    yaws: tuple[float, ...] | None = None
    t0: float = 0.0
    LIST_KEY: ClassVar[str] = "points"

    def __post_init__(self) -> None:
        kind = self.LIST_KEY
        if isinstance(self.times, (str, bytes)) or not hasattr(self.times, "__len__"):
            raise ConfigError(f"{kind} times must be a sequence of numbers")
        times = tuple(_float(f"{kind} times[{i}]", v) for i, v in enumerate(self.times))
        if not times:
            raise ConfigError(f"{kind} must not be empty")
        if isinstance(self.positions, (str, bytes)) or not hasattr(self.positions, "__len__"):
            raise ConfigError(f"{kind} positions must be a sequence of 3-vectors")
        if len(self.positions) != len(times):
            raise ConfigError(f"{kind}: {len(times)} times but {len(self.positions)} positions")
        positions = tuple(_vector(f"{kind} positions[{i}]", p, 3)
                          for i, p in enumerate(self.positions))
        yaws = None
        if self.yaws is not None:
            if isinstance(self.yaws, (str, bytes)) or not hasattr(self.yaws, "__len__"):
                raise ConfigError(f"{kind} yaws must be a sequence of numbers or None")
            if len(self.yaws) != len(times):
                raise ConfigError(f"{kind}: {len(times)} times but {len(self.yaws)} yaws")
            yaws = tuple(_float(f"{kind} yaws[{i}]", v) for i, v in enumerate(self.yaws))
        _check_times(kind, times)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "yaws", yaws)
        object.__setattr__(self, "t0", _float("t0", self.t0))

    def _window(self) -> tuple[float, float]:
        return self.times[0], self.duration

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.positions, dtype=float).reshape(-1, 3)
        y = np.zeros(t.size) if self.yaws is None else np.asarray(self.yaws, dtype=float)
        return t, p, y

    def _list_spec(self) -> list[dict[str, Any]]:
        out = []
        for i, (t, p) in enumerate(zip(self.times, self.positions)):
            e: dict[str, Any] = {"t": t, "position": list(p)}
            if self.yaws is not None:
                e["yaw"] = self.yaws[i]
            out.append(e)
        return out


def _smoothstep5(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk blend sigma(s) = 10 s^3 - 15 s^4 + 6 s^5 and its first two derivatives."""
    s2 = s * s
    return (s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2),
            60.0 * s * (1.0 - 3.0 * s + 2.0 * s2))


@dataclass(frozen=True)
class SetpointSequence(_PointList):
    """Hover setpoints switched at given times, piecewise constant or smoothed.

    Setpoint i (position p_i, yaw psi_i) becomes the reference at t0 + t_i. With
    ``transition == 0`` the reference jumps (reported velocity 0). With ``transition = T > 0``
    it moves from p_(i-1) to p_i over [t0 + t_i, t0 + t_i + T] along the minimum-jerk blend
    p_(i-1) + (p_i - p_(i-1)) sigma((t - t0 - t_i)/T), sigma(s) = 10 s^3 - 15 s^4 + 6 s^5
    (zero velocity and acceleration at both ends; yaw blended the same way, not wrapped).

    Spec: ``{"type": "setpoints", "setpoints": [{"t": 0, "position": [0, 0, -1], "yaw": 0},
    ...], "transition": 2.0, "t0": 0.0}``.

    Attributes
    ----------
    times : tuple of float
        Switch times t_i relative to t0 [s], >= 0, strictly increasing.
    positions : tuple of 3-tuples
        NED setpoints [m].
    yaws : tuple of float or None
        Yaw setpoints [rad]; None means 0.
    t0 : float
        Start time [s].
    transition : float
        Blend time T [s], >= 0 and at most the gap between consecutive switch times.
    """

    TYPE: ClassVar[str] = "setpoints"
    LIST_KEY: ClassVar[str] = "setpoints"
    transition: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        tr = _float("transition", self.transition, nonneg=True)
        for i in range(1, len(self.times) - 1):
            if tr > self.times[i + 1] - self.times[i]:
                raise ConfigError(
                    f"transition {tr} s is longer than the gap between setpoints {i} and "
                    f"{i + 1} ({self.times[i + 1] - self.times[i]} s); shorten it")
        object.__setattr__(self, "transition", tr)

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Time from t0 until the last setpoint is reached [s]."""
        extra = self.transition if len(self.times) > 1 else 0.0
        return self.times[-1] + extra

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        t, p, y = self._arrays()
        n = tau.size
        i = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 1)
        pos, yaw = p[i].copy(), y[i].copy()
        vel, acc = np.zeros((n, 3)), np.zeros((n, 3))
        yaw_rate = np.zeros(n)
        T = self.transition
        if T > 0.0:
            blend = (i >= 1) & (tau - t[i] < T)
            if np.any(blend):
                k = i[blend]
                s = (tau[blend] - t[k]) / T
                sig, dsig, ddsig = _smoothstep5(s)
                dp = p[k] - p[k - 1]
                dy = y[k] - y[k - 1]
                pos[blend] = p[k - 1] + dp * sig[:, None]
                vel[blend] = dp * (dsig / T)[:, None]
                acc[blend] = dp * (ddsig / (T * T))[:, None]
                yaw[blend] = y[k - 1] + dy * sig
                yaw_rate[blend] = dy * dsig / T
        return pos, vel, acc, yaw, yaw_rate

    def to_spec(self) -> dict[str, Any]:
        return {"type": self.TYPE, "t0": self.t0, "transition": self.transition,
                "setpoints": self._list_spec()}

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "SetpointSequence":
        allowed = ["setpoints", "transition", "t0"]
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} for trajectory type 'setpoints'; "
                              f"allowed: {allowed + ['type']}")
        if "setpoints" not in params:
            raise ConfigError("trajectory type 'setpoints' needs a 'setpoints' list")
        times, positions, yaws = _point_list("setpoints", params["setpoints"])
        return cls(times=times, positions=positions, yaws=yaws, t0=params.get("t0", 0.0),
                   transition=params.get("transition", 0.0))


INTERPOLATIONS = ("quintic", "cubic")


@dataclass(frozen=True)
class Waypoints(_PointList):
    """Waypoints (times, positions, optional yaws) joined by a C2 spline (scipy).

    ``interpolation = "quintic"`` (default): one interpolating quintic B-spline through all
    waypoints (scipy ``make_interp_spline``, k=5) with zero velocity AND acceleration at the
    first and last waypoint, so it is C4 between the ends and C2 including the holds before
    and after. ``"cubic"``: clamped cubic spline (scipy ``CubicSpline``, bc 'clamped', zero end
    velocities) -- C2 inside, but the acceleration jumps at the two ends. Yaw is splined the
    same way after ``numpy.unwrap``. Waypoint times are relative to t0; the trajectory holds the
    first waypoint before t0 + t_first and the last after t0 + t_last. At a waypoint time it
    returns the waypoint exactly. Splines can overshoot between waypoints: check the limits.

    Spec: ``{"type": "waypoints", "file": "config/waypoints_example.yaml"}`` or
    ``{"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, -1], "yaw": 0}, ...]}``;
    optional keys ``interpolation`` and ``t0`` (override the file's).

    Attributes
    ----------
    times : tuple of float
        Waypoint times relative to t0 [s], >= 0, strictly increasing (at least 2).
    positions : tuple of 3-tuples
        NED waypoint positions [m].
    yaws : tuple of float or None
        Yaw at each waypoint [rad]; None means yaw 0 throughout.
    t0 : float
        Start time [s].
    interpolation : str
        "quintic" or "cubic".
    """

    TYPE: ClassVar[str] = "waypoints"
    LIST_KEY: ClassVar[str] = "waypoints"
    interpolation: str = "quintic"

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.times) < 2:
            raise ConfigError(f"waypoints need at least 2 entries, got {len(self.times)}")
        if self.interpolation not in INTERPOLATIONS:
            raise ConfigError(f"interpolation must be one of {list(INTERPOLATIONS)}, got "
                              f"{self.interpolation!r}")
        t, p, y = self._arrays()
        y = np.unwrap(y)
        if self.interpolation == "quintic":
            z3 = np.zeros(3)
            ps = make_interp_spline(t, p, k=5, bc_type=([(1, z3), (2, z3)], [(1, z3), (2, z3)]))
            ys = make_interp_spline(t, y, k=5, bc_type=([(1, 0.0), (2, 0.0)],
                                                        [(1, 0.0), (2, 0.0)]))
        else:
            ps = CubicSpline(t, p, bc_type="clamped")
            ys = CubicSpline(t, y, bc_type="clamped")
        object.__setattr__(self, "_splines", (ps, ps.derivative(1), ps.derivative(2),
                                              ys, ys.derivative(1)))
        object.__setattr__(self, "_knots", (t, p, y))

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Time from t0 to the last waypoint [s]."""
        return self.times[-1]

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        ps, dps, ddps, ys, dys = self._splines  # type: ignore[attr-defined]
        pos = np.array(ps(tau), dtype=float).reshape(-1, 3)
        vel = np.array(dps(tau), dtype=float).reshape(-1, 3)
        acc = np.array(ddps(tau), dtype=float).reshape(-1, 3)
        yaw = np.array(ys(tau), dtype=float).reshape(-1)
        yaw_rate = np.array(dys(tau), dtype=float).reshape(-1)
        # Return the waypoints themselves (not the spline's 1e-16-off value) at their times.
        t, p, y = self._knots  # type: ignore[attr-defined]
        j = np.clip(np.searchsorted(t, tau), 0, t.size - 1)
        hit = t[j] == tau
        pos[hit] = p[j[hit]]
        yaw[hit] = y[j[hit]]
        return pos, vel, acc, yaw, yaw_rate

    def to_spec(self) -> dict[str, Any]:
        return {"type": self.TYPE, "t0": self.t0, "interpolation": self.interpolation,
                "waypoints": self._list_spec()}

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "Waypoints":
        allowed = ["file", "waypoints", "interpolation", "t0"]
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} for trajectory type 'waypoints'; "
                              f"allowed: {allowed + ['type']}")
        if ("file" in params) == ("waypoints" in params):
            raise ConfigError("trajectory type 'waypoints' needs exactly one of 'file' "
                              "(a YAML path) or 'waypoints' (an inline list)")
        data: dict[str, Any] = {}
        if "file" in params:
            data.update(load_waypoints_file(params["file"], base_dir))
        data.update({k: v for k, v in params.items() if k != "file"})
        times, positions, yaws = _point_list("waypoints", data["waypoints"])
        return cls(times=times, positions=positions, yaws=yaws, t0=data.get("t0", 0.0),
                   interpolation=data.get("interpolation", "quintic"))


def load_waypoints_file(path: str | os.PathLike,
                        base_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """Read a waypoint YAML file (see config/waypoints_example.yaml).

    The file holds either a list of ``{t, position[, yaw]}`` mappings or a mapping with a
    ``waypoints`` list and optional ``interpolation`` and ``t0``. A relative ``path`` is taken
    relative to ``base_dir`` when given (e.g. the scenario file's folder), else to the CWD.

    Returns
    -------
    dict
        With key ``waypoints`` and possibly ``interpolation``, ``t0`` (not yet validated).
    """
    import yaml  # local import: only waypoint files need PyYAML

    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"waypoints 'file' must be a path string, got {path!r}")
    p = Path(path)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read waypoint file {str(p)!r}: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"waypoint file {str(p)!r} is not valid YAML: {exc}") from None
    if isinstance(data, list):
        return {"waypoints": data}
    if isinstance(data, Mapping):
        unknown = sorted(set(data) - {"waypoints", "interpolation", "t0"})
        if unknown:
            raise ConfigError(f"waypoint file {str(p)!r} has unknown key(s) {unknown}; "
                              "allowed: ['waypoints', 'interpolation', 't0']")
        if "waypoints" not in data:
            raise ConfigError(f"waypoint file {str(p)!r} lacks the 'waypoints' list")
        return dict(data)
    raise ConfigError(f"waypoint file {str(p)!r} must hold a list of waypoints or a mapping "
                      f"with a 'waypoints' list, got {type(data).__name__}")


# ============================================================================ sampled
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
        self._t0 = _float("t0", t0)
        self._dt = _float("dt", dt, positive=True)
        pos = self._rows("positions", positions)
        n = pos.shape[0]
        yaw = self._column("yaws", yaws, n)
        vel = (self._rows("velocities", velocities, n) if velocities is not None
               else self._gradient(pos))
        acc = (self._rows("accelerations", accelerations, n) if accelerations is not None
               else self._gradient(vel))
        yaw_rate = self._gradient(np.unwrap(yaw))
        self._given = (velocities is not None, accelerations is not None)
        self._pos, self._vel, self._acc = _readonly(pos), _readonly(vel), _readonly(acc)
        self._yaw, self._yaw_rate = _readonly(yaw), _readonly(yaw_rate)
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

    def sample_many(self, times: Sequence[float] | np.ndarray) -> TrajectorySamples:
        t = _times_array(times)
        n, dt, t0 = self._pos.shape[0], self._dt, self._t0
        kr = (t - t0) / dt
        k_near = np.rint(kr)
        on_grid = (np.abs(t - (t0 + k_near * dt)) <= self.snap_tolerance) \
            & (k_near >= 0) & (k_near <= n - 1)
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
        return _pack(pos, vel, acc, yaw, yaw_rate)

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
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} for trajectory type 'sampled'; "
                              f"allowed: {allowed + ['type']}")
        missing = [k for k in ("t0", "dt", "positions", "yaws") if k not in params]
        if missing:
            raise ConfigError(f"trajectory type 'sampled' lacks required key(s) {missing}")
        return cls(**dict(params))


# ============================================================================ factory
TRAJECTORY_TYPES: dict[str, type[Trajectory]] = {
    cls.TYPE: cls for cls in (Circle, Helix, ComplexHelix, Setpoint, Hover, SetpointSequence,
                              FigureEight, Lissajous, Waypoints, SampledTrajectory)
}
"""Spec ``type`` -> class, for :func:`make_trajectory`."""


def make_trajectory(spec: Mapping[str, Any] | Trajectory,
                    base_dir: str | os.PathLike | None = None) -> Trajectory:
    """Build a trajectory from a spec mapping (scenario YAML) or return a Trajectory unchanged.

    Parameters
    ----------
    spec : mapping
        ``{"type": <one of TRAJECTORY_TYPES>, <parameters of that class>...}``, e.g.
        ``{"type": "circle", "radius": 1.0, "omega": 0.1, "altitude": 4.0}`` or
        ``{"type": "waypoints", "file": "path.yaml"}``. Missing parameters take the defaults
        (the paper's values for circle, helix, complex_helix and setpoint).
    base_dir : path, optional
        Folder that relative waypoint ``file`` paths are resolved against.

    Raises
    ------
    ConfigError
        Unknown type or key, wrong lengths, non-finite values, non-increasing times...
    """
    if isinstance(spec, Trajectory):
        return spec
    if not isinstance(spec, Mapping):
        raise ConfigError(f"a trajectory spec must be a mapping with a 'type' key, got "
                          f"{type(spec).__name__}")
    if "type" not in spec:
        raise ConfigError(f"trajectory spec lacks 'type'; known types: {sorted(TRAJECTORY_TYPES)}")
    kind = spec["type"]
    if kind not in TRAJECTORY_TYPES:
        raise ConfigError(f"unknown trajectory type {kind!r}; known types: "
                          f"{sorted(TRAJECTORY_TYPES)}")
    params = {k: v for k, v in spec.items() if k != "type"}
    try:
        return TRAJECTORY_TYPES[kind].from_mapping(params, base_dir)
    except TypeError as exc:  # e.g. a wrong container type deep inside
        raise ConfigError(f"bad parameters for trajectory type {kind!r}: {exc}") from None


# ============================================================================ limits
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
        return _float(name, value, positive=True, allow_inf=True)
    vec = np.array(_vector(name, value, 3))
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
    dt = _float("dt", dt, positive=True)
    vlim, alim = _limit_arg("v_max", v_max), _limit_arg("a_max", a_max)
    t = _grid(traj.t0, dt, traj._span(duration))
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
