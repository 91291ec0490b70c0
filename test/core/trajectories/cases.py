"""Shared trajectory cases of the quad_mpc.trajectories tests."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from quad_mpc.trajectories import (Circle, ComplexHelix, FigureEight, Helix, Lissajous,
                                   SetpointSequence, Trajectory, Waypoints, make_trajectory)

REPO = Path(__file__).resolve().parents[3]
EXAMPLE = REPO / "config" / "waypoints_example.yaml"
RNG = np.random.default_rng(20240601)

WPS = [{"t": 0.0, "position": [0.0, 0.0, -1.0], "yaw": 0.0},
       {"t": 3.0, "position": [1.0, 0.5, -2.0], "yaw": 0.5},
       {"t": 7.0, "position": [2.0, -1.0, -2.5], "yaw": 3.0},
       {"t": 8.5, "position": [0.5, 0.0, -1.5], "yaw": -3.0},   # wraps: unwrapped to ~3.28
       {"t": 12.0, "position": [0.0, 0.0, -1.0], "yaw": -2.5}]


def analytic_cases() -> list[Trajectory]:
    """One instance per analytic type, with non-default parameters where they exist."""
    return [
        Circle(radius=1.5, omega=0.3, center=(1.0, -2.0), altitude=3.0, phase=0.4, t0=2.0),
        Helix(radius=0.7, omega=-0.2, center=(0.5, 0.5), altitude=1.0, climb_rate=0.5,
              t0=1.0),
        ComplexHelix(radius=2.0, omega=0.15, phase=0.3, climb_rate=0.2),
        FigureEight(size=2.0, omega=0.25, center=(1.0, 1.0), altitude=2.0),
        Lissajous(amplitude=(1.0, 0.5, 0.3), omega=(0.2, 0.3, 0.1), phase=(0.1, 0.2, 0.3)),
        SetpointSequence(times=(0.0, 2.0, 6.0), positions=((0, 0, -1), (1, 2, -3), (0, 1, -2)),
                         yaws=(0.0, 1.0, -0.5), transition=3.0),
        Waypoints.from_mapping({"waypoints": WPS}),
        Waypoints.from_mapping({"waypoints": WPS, "interpolation": "cubic", "t0": 1.5}),
    ]


def active_times(tr: Trajectory, n: int = 40) -> np.ndarray:
    """Random times well inside the active interval (away from holds)."""
    end = tr.t0 + (tr.duration if math.isfinite(tr.duration) else 60.0)
    return RNG.uniform(tr.t0 + 0.05, end - 0.05, n)


def paper_times() -> np.ndarray:
    """200 random times over the paper's 300 s runs."""
    return RNG.uniform(0.0, 300.0, 200)


def assert_paper_formula(kind: str, x: Callable, y: Callable, z: Callable) -> None:
    """The default ``kind`` trajectory is x(t), y(t), z(t) to 1e-12 with yaw 0 throughout."""
    t = paper_times()
    tr = make_trajectory({"type": kind})
    pos = tr.sample_many(t).position
    for axis, f in enumerate((x, y, z)):
        np.testing.assert_allclose(pos[:, axis], f(t), rtol=0, atol=1e-12)
    assert_constant_zero_yaw(tr, t)


def assert_constant_zero_yaw(tr: Trajectory, t: np.ndarray) -> None:
    """The paper's references keep yaw 0 and yaw rate 0."""
    samples = tr.sample_many(t)
    np.testing.assert_array_equal(samples.yaw, 0.0)
    np.testing.assert_array_equal(samples.yaw_rate, 0.0)


def assert_horizontal_motion_repeats(tr: Trajectory) -> None:
    """One ``period`` later the x-y position is the same."""
    a, b = tr.sample(3.0).position, tr.sample(3.0 + tr.period).position
    np.testing.assert_allclose(a[:2], b[:2], atol=1e-12)
