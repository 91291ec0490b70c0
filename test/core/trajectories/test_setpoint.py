"""Tests of quad_mpc.trajectories.setpoint."""

from __future__ import annotations

import numpy as np

from quad_mpc.trajectories import Hover, Setpoint, SetpointSequence, make_trajectory

from .cases import assert_constant_zero_yaw, paper_times


def test_paper_step_is_its_setpoint():
    t = paper_times()
    step = make_trajectory({"type": "setpoint"})
    samples = step.sample_many(t)
    np.testing.assert_array_equal(samples.position, np.tile([3.0, 2.0, -5.0], (t.size, 1)))
    np.testing.assert_array_equal(samples.velocity, 0.0)
    assert_constant_zero_yaw(step, t)
    assert Setpoint().period is None


def test_hover_holds_the_origin():
    hover = make_trajectory({"type": "hover"})
    assert isinstance(hover, Hover)
    np.testing.assert_array_equal(hover.sample(12.0).position, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(hover.sample(12.0).velocity, 0.0)


def test_setpoint_sequence_piecewise_constant():
    tr = make_trajectory({"type": "setpoints", "setpoints": [
        {"t": 0.0, "position": [0, 0, -1]}, {"t": 5.0, "position": [1, 2, -3], }]})
    np.testing.assert_array_equal(tr.sample(4.999).position, [0, 0, -1])
    np.testing.assert_array_equal(tr.sample(5.0).position, [1, 2, -3])
    np.testing.assert_array_equal(tr.sample(100.0).position, [1, 2, -3])
    np.testing.assert_array_equal(tr.sample(5.0).velocity, 0.0)
    smooth = SetpointSequence(times=(0.0, 5.0), positions=((0, 0, -1), (1, 2, -3)),
                              transition=2.0)
    np.testing.assert_allclose(smooth.sample(6.0).position, [0.5, 1.0, -2.0], atol=1e-15)
    np.testing.assert_array_equal(smooth.sample(7.0).position, [1, 2, -3])
    assert smooth.duration == 7.0
