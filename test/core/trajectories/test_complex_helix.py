"""Tests of quad_mpc.trajectories.complex_helix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import ComplexHelix

from .cases import assert_horizontal_motion_repeats, assert_paper_formula


def test_paper_complex_helix_matches_its_formula():
    assert_paper_formula("complex_helix", lambda t: np.cos(0.05 * t) - np.cos(0.05 * t) ** 3,
                         lambda t: np.sin(0.05 * t) - np.sin(0.05 * t) ** 3,
                         lambda t: -0.3 * t)


def test_complex_helix_period():
    assert ComplexHelix().period == pytest.approx(2 * math.pi / 0.05)
    assert_horizontal_motion_repeats(ComplexHelix())
