"""Tests of quad_mpc.trajectories.circle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import Circle, make_trajectory

from .cases import assert_constant_zero_yaw, assert_horizontal_motion_repeats, paper_times


def test_paper_circle_matches_its_formula():
    t = paper_times()
    circle = make_trajectory({"type": "circle"})
    pos = circle.sample_many(t).position
    np.testing.assert_allclose(pos[:, 0], np.sin(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 1], np.cos(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 2], -4.0, rtol=0, atol=1e-12)
    assert_constant_zero_yaw(circle, t)


def test_circle_period():
    assert Circle().period == pytest.approx(2 * math.pi / 0.1)
    assert_horizontal_motion_repeats(Circle())


def test_time_shift():
    a, b = Circle(), Circle(t0=10.0)
    np.testing.assert_array_equal(b.sample(13.0).position, a.sample(3.0).position)
    np.testing.assert_array_equal(b.sample(4.0).position, a.sample(0.0).position)
    np.testing.assert_array_equal(b.sample(4.0).velocity, 0.0)
    assert np.linalg.norm(b.sample(10.0).velocity) == pytest.approx(0.1)
