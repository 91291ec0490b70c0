"""The 3-D Lissajous curve: one sinusoid per axis."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from quad_mpc.trajectories.analytic import AnalyticTrajectory, pair, param, triple
from quad_mpc.trajectories.validation import real
from quad_sim.errors import ConfigError


def amplitudes(name: str, value: Any) -> tuple[float, ...]:
    """Check: three finite amplitudes [m], each >= 0."""
    amp = triple(name, value)
    for i, a in enumerate(amp):
        if a < 0.0:
            raise ConfigError(f"{name}[{i}] must be >= 0, got {a}")
    return amp


@dataclass(frozen=True)
class Lissajous(AnalyticTrajectory):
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
        As for :class:`~quad_mpc.trajectories.circle.Circle`.
    """

    TYPE: ClassVar[str] = "lissajous"
    amplitude: tuple[float, float, float] = param((1.0, 1.0, 0.0), amplitudes)
    omega: tuple[float, float, float] = param((0.1, 0.15, 0.0), triple)
    phase: tuple[float, float, float] = param((0.0, 0.0, 0.0), triple)
    center: tuple[float, float] = param((0.0, 0.0), pair)
    altitude: float = param(4.0, real)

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
