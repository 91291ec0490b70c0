"""Tests of quad_mpc.trajectories.helix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import Helix, make_trajectory

from .cases import assert_constant_zero_yaw, paper_times


def test_paper_helix_matches_its_formula():
    t = paper_times()
    helix = make_trajectory({"type": "helix"})
    pos = helix.sample_many(t).position
    np.testing.assert_allclose(pos[:, 0], np.sin(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 1], np.cos(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 2], -0.3 * t, rtol=0, atol=1e-12)
    assert_constant_zero_yaw(helix, t)


def test_helix_period():
    assert Helix().period == pytest.approx(2 * math.pi / 0.1)


def test_finite_duration_holds_end():
    tr = Helix(duration=20.0)
    np.testing.assert_array_equal(tr.sample(50.0).position, tr.sample(20.0).position)
    np.testing.assert_array_equal(tr.sample(50.0).velocity, 0.0)
    assert tr.sample(20.0).velocity[2] == -0.3
