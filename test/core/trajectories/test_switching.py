"""Tests of quad_mpc.trajectories.switching: the published span, the size guard and the join of
the old and new reference at a run-time switch."""

from __future__ import annotations

import numpy as np
import pytest

from quad_mpc.trajectories import (SampledTrajectory, grid_size, make_trajectory,
                                   published_span, sample_reference, splice)
from quad_mpc.trajectories.switching import MAX_SAMPLES, check_sample_count
from quad_sim.errors import ConfigError


def test_published_span():
    circle = make_trajectory({"type": "circle"})
    finite = make_trajectory({"type": "circle", "duration": 7.5})
    assert published_span(circle, 0.0, 120.0) == 120.0
    assert published_span(finite, 0.0, 120.0) == 7.5
    assert published_span(finite, 3.0, 120.0) == 3.0


def test_splice_keeps_old_rows_and_starts_new_at_switch():
    old = make_trajectory({"type": "circle", "radius": 2.0}).discretize(0.05, 10.0)
    new = make_trajectory({"type": "helix", "radius": 1.0})
    out = splice(old, new, 2.5, 4.0)
    assert (out.t0, out.dt, out.name) == (old.t0, old.dt, "helix")
    assert len(out) == 131                               # grid up to 2.5 + 4.0 s at 0.05 s
    k = int(np.count_nonzero(out.times < 2.5))
    assert k == 50
    np.testing.assert_array_equal(out.positions[:k], old.positions[:k])
    np.testing.assert_array_equal(out.velocities[:k], old.velocities[:k])
    s = new.sample_many(out.times[k:] - 2.5)
    np.testing.assert_array_equal(out.positions[k:], s.position)
    np.testing.assert_array_equal(out.velocities[k:], s.velocity)
    np.testing.assert_array_equal(out.positions[k], new.sample(0.0).position)  # its start


def test_splice_after_the_old_end_holds_the_old_end():
    old = make_trajectory({"type": "circle"}).discretize(0.1, 1.0)
    new = make_trajectory({"type": "setpoint", "position": [1.0, 2.0, -3.0]})
    out = splice(old, new, 2.0, 1.0)
    k = int(np.count_nonzero(out.times < 2.0))
    assert len(old) == 11 and k == 20 and len(out) == 31
    np.testing.assert_array_equal(out.positions[:11], old.positions)
    np.testing.assert_array_equal(out.positions[11:k], np.repeat(old.positions[-1:], 9, 0))
    assert not np.any(out.velocities[11:k])              # the hold has zero velocity
    np.testing.assert_array_equal(out.positions[k:], np.tile([1.0, 2.0, -3.0], (11, 1)))


def test_splice_before_the_grid_start_is_all_new():
    old = SampledTrajectory(5.0, 0.5, np.zeros((3, 3)), np.zeros(3))
    new = make_trajectory({"type": "setpoint", "position": [1.0, 0.0, -1.0]})
    out = splice(old, new, 1.0, 10.0)
    assert out.t0 == 5.0 and len(out) == 13              # 5.0 .. 11.0 s
    np.testing.assert_array_equal(out.positions, np.tile([1.0, 0.0, -1.0], (13, 1)))


def test_splice_refuses_oversized_grids():
    old = make_trajectory({"type": "circle"}).discretize(0.01, 1.0)
    with pytest.raises(ConfigError, match="samples"):
        splice(old, make_trajectory({"type": "circle"}), 1e5, 1e5)



def test_sample_reference_is_discretize_within_the_guard():
    tr = make_trajectory({"type": "helix"})
    a, b = sample_reference(tr, 0.05, 7.3), tr.discretize(0.05, 7.3)
    assert len(a) == len(b) == grid_size(7.3, 0.05)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    with pytest.raises(ConfigError, match=f"at most {MAX_SAMPLES}"):
        sample_reference(tr, 1e-4, MAX_SAMPLES * 1e-4)   # one sample too many


def test_check_sample_count_boundary():
    check_sample_count(MAX_SAMPLES)
    with pytest.raises(ConfigError, match="raise sample_dt or lower duration"):
        check_sample_count(MAX_SAMPLES + 1)


def test_splice_exactly_at_a_grid_time_starts_new_there():
    old = make_trajectory({"type": "circle"}).discretize(0.1, 5.0)
    new = make_trajectory({"type": "setpoint"})
    out = splice(old, new, 2.0, 1.0)
    k = int(np.count_nonzero(out.times < 2.0))
    np.testing.assert_array_equal(out.positions[:k], old.positions[:k])
    np.testing.assert_array_equal(out.positions[k], new.sample(0.0).position)
    assert out.times[k] == pytest.approx(2.0, abs=1e-12)
    assert len(out) == grid_size(3.0, 0.1)               # grid 0 .. 3.0 s


def test_splice_of_a_trajectory_into_itself_at_time_zero_is_a_fresh_discretize():
    tr = make_trajectory({"type": "complex_helix", "radius": 2.0})
    old = tr.discretize(0.02, 3.0)
    out = splice(old, tr, 0.0, 6.0)
    fresh = tr.discretize(0.02, 6.0)
    np.testing.assert_array_equal(out.positions, fresh.positions)
    np.testing.assert_array_equal(out.velocities, fresh.velocities)
    np.testing.assert_array_equal(out.accelerations, fresh.accelerations)
    np.testing.assert_array_equal(out.yaws, fresh.yaws)


def test_splice_respects_the_new_trajectorys_own_start():
    old = SampledTrajectory(0.0, 0.5, np.zeros((5, 3)), np.zeros(5))
    new = make_trajectory({"type": "circle", "t0": 1.0, "duration": 2.0})
    out = splice(old, new, 1.0, new.duration)
    # Ends at the first grid time >= switch + new.t0 + span = 4.0 s.
    assert out.times[-1] == 4.0 and len(out) == 9
    s = new.sample_many(out.times[2:] - 1.0)
    np.testing.assert_array_equal(out.positions[2:], s.position)

