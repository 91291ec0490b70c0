"""The figure eight (lemniscate of Gerono) at constant altitude."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_mpc.trajectories.analytic import PlanarCurve, pair, param
from quad_mpc.trajectories.validation import nonneg_real, real


@dataclass(frozen=True)
class FigureEight(PlanarCurve):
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
        As for :class:`~quad_mpc.trajectories.circle.Circle`.
    """

    TYPE: ClassVar[str] = "figure_eight"
    size: float = param(1.0, nonneg_real)
    omega: float = param(0.1, real)
    center: tuple[float, float] = param((0.0, 0.0), pair)
    altitude: float = param(4.0, real)
    phase: float = param(0.0, real)

    def _planar(self, th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        a, w = self.size, self.omega
        s, c = np.sin(th), np.cos(th)
        s2, c2 = np.sin(2.0 * th), np.cos(2.0 * th)
        return ((a * s, 0.5 * a * s2), (a * w * c, a * w * c2),
                (-a * w * w * s, -2.0 * a * w * w * s2))
