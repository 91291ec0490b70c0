"""Tests of quad_mpc.trajectories.helix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import Helix

from .cases import assert_paper_formula


def test_paper_helix_matches_its_formula():
    assert_paper_formula("helix", lambda t: np.sin(0.1 * t), lambda t: np.cos(0.1 * t),
                         lambda t: -0.3 * t)


def test_helix_period():
    assert Helix().period == pytest.approx(2 * math.pi / 0.1)


def test_finite_duration_holds_end():
    tr = Helix(duration=20.0)
    np.testing.assert_array_equal(tr.sample(50.0).position, tr.sample(20.0).position)
    np.testing.assert_array_equal(tr.sample(50.0).velocity, 0.0)
    assert tr.sample(20.0).velocity[2] == -0.3
