"""The helix: a circle in x-y while climbing (the paper's section 4 helix by default)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_mpc.trajectories.analytic import ClimbingCurve
from quad_mpc.trajectories.circle import circle_xy


@dataclass(frozen=True)
class Helix(ClimbingCurve):
    """Circle in x-y while climbing at a constant rate (paper section 4 with the defaults).

    x = cx + R sin(w tau + phase), y = cy + R cos(w tau + phase),
    z = -(altitude + climb_rate tau). Defaults: x = sin(0.1 t), y = cos(0.1 t), z = -0.3 t.

    Attributes
    ----------
    radius, omega, center, phase
        As for :class:`~quad_mpc.trajectories.circle.Circle`.
    altitude : float
        Height at tau = 0 [m].
    climb_rate : float
        Vertical speed upward [m/s] (negative descends).
    """

    TYPE: ClassVar[str] = "helix"

    def _planar(self, th: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        return circle_xy(self.radius, self.omega, th)
