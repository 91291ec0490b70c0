"""Constant references: one setpoint (the paper's step), hover, and a sequence of setpoints."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np

from quad_mpc.trajectories.analytic import AnalyticTrajectory, param, triple
from quad_mpc.trajectories.point_list import PointList, parse_point_list
from quad_mpc.trajectories.validation import real, unknown_keys
from quad_sim.errors import ConfigError


@dataclass(frozen=True)
class Setpoint(AnalyticTrajectory):
    """Constant position/yaw reference: the step of the paper's Figure 3 by default.

    Attributes
    ----------
    position : tuple of 3 float
        NED position [m]; default (3, 2, -5) as in the paper.
    """

    TYPE: ClassVar[str] = "setpoint"
    position: tuple[float, float, float] = param((3.0, 2.0, -5.0), triple)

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
    position: tuple[float, float, float] = param((0.0, 0.0, 0.0), triple)


def smoothstep5(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk blend sigma(s) = 10 s^3 - 15 s^4 + 6 s^5 and its first two derivatives."""
    s2 = s * s
    return (s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2),
            60.0 * s * (1.0 - 3.0 * s + 2.0 * s2))


@dataclass(frozen=True)
class SetpointSequence(PointList):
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
    OPTION_KEY: ClassVar[str] = "transition"
    transition: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        tr = real("transition", self.transition, nonneg=True)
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
                sig, dsig, ddsig = smoothstep5(s)
                dp = p[k] - p[k - 1]
                dy = y[k] - y[k - 1]
                pos[blend] = p[k - 1] + dp * sig[:, None]
                vel[blend] = dp * (dsig / T)[:, None]
                acc[blend] = dp * (ddsig / (T * T))[:, None]
                yaw[blend] = y[k - 1] + dy * sig
                yaw_rate[blend] = dy * dsig / T
        return pos, vel, acc, yaw, yaw_rate

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "SetpointSequence":
        allowed = ["setpoints", "transition", "t0"]
        unknown_keys('setpoints', params, allowed)
        if "setpoints" not in params:
            raise ConfigError("trajectory type 'setpoints' needs a 'setpoints' list")
        times, positions, yaws = parse_point_list("setpoints", params["setpoints"])
        return cls(times=times, positions=positions, yaws=yaws, t0=params.get("t0", 0.0),
                   transition=params.get("transition", 0.0))

