"""The paper's 'complex helix': an astroid-like x-y curve while climbing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_mpc.trajectories.analytic import ClimbingCurve, param
from quad_mpc.trajectories.validation import real


@dataclass(frozen=True)
class ComplexHelix(ClimbingCurve):
    """The paper's 'complex helix' (section 4 with the defaults).

    With a = w tau + phase: x = cx + R (cos a - cos^3 a), y = cy + R (sin a - sin^3 a),
    z = -(altitude + climb_rate tau). Defaults: x = cos(0.05 t) - cos^3(0.05 t),
    y = sin(0.05 t) - sin^3(0.05 t), z = -0.3 t. Period 2 pi / w.

    Attributes
    ----------
    radius : float
        Scale R [m], >= 0 (the curve's x-y extent is +-0.385 R).
    omega, center, altitude, climb_rate, phase
        As for :class:`~quad_mpc.trajectories.helix.Helix` (default omega 0.05 rad/s).
    """

    TYPE: ClassVar[str] = "complex_helix"
    omega: float = param(0.05, real)

    def _planar(self, th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        r, w = self.radius, self.omega
        s, c = np.sin(th), np.cos(th)
        # d/da and d2/da2 of (cos a - cos^3 a) and (sin a - sin^3 a).
        dx, ddx = s * (3.0 * c * c - 1.0), 3.0 * c ** 3 - c - 6.0 * c * s * s
        dy, ddy = c * (1.0 - 3.0 * s * s), 3.0 * s ** 3 - s - 6.0 * s * c * c
        return ((r * (c - c ** 3), r * (s - s ** 3)), (r * w * dx, r * w * dy),
                (r * w * w * ddx, r * w * w * ddy))
