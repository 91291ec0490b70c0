"""Shared machinery of the analytic trajectory families (closed-form position and derivatives).

:class:`AnalyticTrajectory` is a frozen dataclass whose fields each carry their own check
(:func:`param`), run once on construction; :class:`PlanarCurve` is the common shape of the
circle, helices and figure eight: a curve in x-y of the phase angle omega tau + phase, around a
center, at an altitude that is constant unless a subclass lets it climb.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from quad_mpc.trajectories.base import Trajectory
from quad_mpc.trajectories.validation import nonneg_real, positive_duration, real, vector

Check = Callable[[str, Any], Any]
"""A field check: (field name, given value) -> validated value, or raise ConfigError."""


def param(default: Any, check: Check) -> Any:
    """A dataclass field with default ``default`` that ``check`` validates on construction."""
    return dataclasses.field(default=default, metadata={"check": check})


def pair(name: str, value: Any) -> tuple[float, ...]:
    """Check: two finite numbers, e.g. a horizontal center (x, y) [m]."""
    return vector(name, value, 2)


def triple(name: str, value: Any) -> tuple[float, ...]:
    """Check: three finite numbers, e.g. an NED position [m]."""
    return vector(name, value, 3)


@dataclass(frozen=True)
class AnalyticTrajectory(Trajectory):
    """Fields shared by the analytic trajectories: start, duration, constant yaw.

    Attributes
    ----------
    t0 : float
        Start time [s].
    duration : float
        Time from t0 to the end [s], > 0; None or inf (the default) mean unbounded.
    yaw : float
        Constant yaw [rad].

    Subclasses declare their own fields with :func:`param`; all fields are checked in
    declaration order, so the first wrong one is the one reported.
    """

    t0: float = param(0.0, real)
    duration: float = param(math.inf, positive_duration)
    yaw: float = param(0.0, real)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            if check is not None:
                object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))

    def _yaw(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The constant yaw and its zero rate, shape (n,) each."""
        return np.full(n, self.yaw), np.zeros(n)


class PlanarCurve(AnalyticTrajectory):
    """A curve in x-y of th = omega tau + phase around ``center``, at ``altitude``.

    Subclasses are dataclasses that declare the fields ``omega`` [rad/s], ``center`` (2,) [m],
    ``altitude`` [m] (z = -altitude in NED) and ``phase`` [rad] (in the order their spec
    lists them) and provide :meth:`_planar`; :meth:`_vertical` keeps the altitude constant
    unless overridden.
    """

    omega: float
    center: tuple[float, float]
    altitude: float
    phase: float

    @property
    def period(self) -> float | None:
        """2 pi / |omega| [s], None when omega is 0."""
        return 2.0 * math.pi / abs(self.omega) if self.omega != 0.0 else None

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        th = self.omega * tau + self.phase
        (x, y), (vx, vy), (ax, ay) = self._planar(th)
        z, vz, az = self._vertical(tau)
        pos = np.column_stack([self.center[0] + x, self.center[1] + y, z])
        vel = np.column_stack([vx, vy, vz])
        acc = np.column_stack([ax, ay, az])
        return (pos, vel, acc) + self._yaw(tau.size)

    @abc.abstractmethod
    def _planar(self, th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """Offsets from the center at phase angles ``th`` (n,): ((x, y), (vx, vy), (ax, ay)).

        Positions [m], their time derivatives [m/s] and [m/s^2], each shape (n,).
        """

    def _vertical(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """z [m], vz [m/s], az [m/s^2] at tau (n,): constant altitude."""
        z = np.zeros_like(tau)
        return np.full_like(tau, -self.altitude), z, z


@dataclass(frozen=True)
class ClimbingCurve(PlanarCurve):
    """A :class:`PlanarCurve` climbing at a constant rate: z = -(altitude + climb_rate tau).

    Attributes
    ----------
    radius : float
        Size of the x-y curve [m], >= 0.
    omega : float
        Rate of the phase angle [rad/s].
    center : tuple of 2 float
        (cx, cy) [m].
    altitude : float
        Height at tau = 0 [m].
    climb_rate : float
        Vertical speed upward [m/s] (negative descends).
    phase : float
        Phase offset [rad].
    """

    radius: float = param(1.0, nonneg_real)
    omega: float = param(0.1, real)
    center: tuple[float, float] = param((0.0, 0.0), pair)
    altitude: float = param(0.0, real)
    climb_rate: float = param(0.3, real)
    phase: float = param(0.0, real)

    def _vertical(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (-(self.altitude + self.climb_rate * tau), np.full_like(tau, -self.climb_rate),
                np.zeros_like(tau))
