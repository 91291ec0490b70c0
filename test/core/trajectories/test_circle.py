"""Tests of quad_mpc.trajectories.circle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import Circle

from .cases import assert_horizontal_motion_repeats, assert_paper_formula


def test_paper_circle_matches_its_formula():
    assert_paper_formula("circle", lambda t: np.sin(0.1 * t), lambda t: np.cos(0.1 * t),
                         lambda t: np.full_like(t, -4.0))


def test_circle_period():
    assert Circle().period == pytest.approx(2 * math.pi / 0.1)
    assert_horizontal_motion_repeats(Circle())


def test_time_shift():
    a, b = Circle(), Circle(t0=10.0)
    np.testing.assert_array_equal(b.sample(13.0).position, a.sample(3.0).position)
    np.testing.assert_array_equal(b.sample(4.0).position, a.sample(0.0).position)
    np.testing.assert_array_equal(b.sample(4.0).velocity, 0.0)
    assert np.linalg.norm(b.sample(10.0).velocity) == pytest.approx(0.1)
