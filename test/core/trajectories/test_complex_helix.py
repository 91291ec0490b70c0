"""Tests of quad_mpc.trajectories.complex_helix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import ComplexHelix, make_trajectory

from .cases import assert_constant_zero_yaw, assert_horizontal_motion_repeats, paper_times


def test_paper_complex_helix_matches_its_formula():
    t = paper_times()
    ch = make_trajectory({"type": "complex_helix"})
    pos = ch.sample_many(t).position
    c, s = np.cos(0.05 * t), np.sin(0.05 * t)
    np.testing.assert_allclose(pos[:, 0], c - c ** 3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 1], s - s ** 3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 2], -0.3 * t, rtol=0, atol=1e-12)
    assert_constant_zero_yaw(ch, t)


def test_complex_helix_period():
    assert ComplexHelix().period == pytest.approx(2 * math.pi / 0.05)
    assert_horizontal_motion_repeats(ComplexHelix())
