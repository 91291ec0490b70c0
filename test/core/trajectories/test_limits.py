"""Tests of quad_mpc.trajectories.limits."""

from __future__ import annotations

import pytest

from quad_mpc.trajectories import Circle, Helix, check_limits
from quad_sim.errors import ConfigError


def test_check_limits_modes():
    tr = Circle(radius=2.0, omega=0.5)          # |v| = 1 m/s, |a| = 0.5 m/s^2
    assert check_limits(tr, 1.0, 0.5, 0.1, duration=20.0) == []   # exactly at the limits
    found = check_limits(tr, 0.8, 0.6, 0.1, duration=20.0)
    assert [(v.quantity, v.axis) for v in found] == [("velocity", "norm")]
    assert found[0].max_value == pytest.approx(1.0) and found[0].fraction == 1.0
    per_axis = check_limits(Helix(), [1.0, 1.0, 0.2], None, 0.5, duration=10.0)
    assert [(v.quantity, v.axis) for v in per_axis] == [("velocity", "z")]
    assert per_axis[0].max_value == pytest.approx(0.3)
    with pytest.raises(ConfigError, match="exceeds the vehicle limits"):
        check_limits(tr, 0.8, None, 0.1, mode="refuse", duration=20.0)
    with pytest.raises(ConfigError, match="mode"):
        check_limits(tr, 0.8, None, 0.1, mode="ignore", duration=20.0)
    with pytest.raises(ConfigError, match="infinite duration"):
        check_limits(tr, 0.8, None, 0.1)
