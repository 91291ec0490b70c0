"""Tests of quad_mpc.trajectories.figure_eight."""

from __future__ import annotations

import math

import pytest

from quad_mpc.trajectories import FigureEight

from .cases import assert_horizontal_motion_repeats


def test_figure_eight_period():
    assert FigureEight(omega=0.5).period == pytest.approx(2 * math.pi / 0.5)
    assert_horizontal_motion_repeats(FigureEight())
