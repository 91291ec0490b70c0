"""Tests of quad_mpc.trajectories.lissajous."""

from __future__ import annotations

import math

import pytest

from quad_mpc.trajectories import Lissajous


def test_lissajous_period():
    # wx : wy = 2 : 3 -> common period 2 pi * 2 / 0.2 (wz unused: amplitude 0).
    assert Lissajous(amplitude=(1, 1, 0), omega=(0.2, 0.3, 0.7)).period == \
        pytest.approx(2 * math.pi * 2 / 0.2)
    assert Lissajous(omega=(0.1, 0.1 * math.sqrt(2), 0.0)).period is None
