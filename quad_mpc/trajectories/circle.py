"""The horizontal circle at constant altitude (the paper's section 4 circle by default)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_mpc.trajectories.analytic import PlanarCurve, pair, param
from quad_mpc.trajectories.validation import nonneg_real, real


def circle_xy(radius: float, omega: float,
              th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """x = R sin th, y = R cos th and their time derivatives for th = omega tau + phase.

    Parameters
    ----------
    radius : float
        R [m].
    omega : float
        d(th)/dt [rad/s].
    th : ndarray, shape (n,)
        Phase angles [rad].

    Returns
    -------
    ((x, y), (vx, vy), (ax, ay))
        Offsets from the center [m], [m/s], [m/s^2], each shape (n,).
    """
    r, w = radius, omega
    s, c = np.sin(th), np.cos(th)
    return (r * s, r * c), (r * w * c, -r * w * s), (-r * w * w * s, -r * w * w * c)


@dataclass(frozen=True)
class Circle(PlanarCurve):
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
    radius: float = param(1.0, nonneg_real)
    omega: float = param(0.1, real)
    center: tuple[float, float] = param((0.0, 0.0), pair)
    altitude: float = param(4.0, real)
    phase: float = param(0.0, real)

    def _planar(self, th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        return circle_xy(self.radius, self.omega, th)
