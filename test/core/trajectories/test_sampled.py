"""Tests of quad_mpc.trajectories.base.SampledTrajectory."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from quad_mpc.trajectories import Circle, Helix, SampledTrajectory, make_trajectory
from quad_sim.errors import ConfigError


def test_discretize_grid_and_exactness():
    tr = Circle(t0=1.0)
    d = tr.discretize(0.25, duration=10.0)
    assert len(d) == 41 and d.duration == 10.0
    k = np.arange(41)
    np.testing.assert_array_equal(d.times, 1.0 + k * 0.25)
    s = d.sample_many(d.times)
    ref = tr.sample_many(1.0 + k * 0.25)
    # Bit-identical on the grid: to the stored arrays and to the analytic trajectory.
    assert np.array_equal(s.position, d.positions) and np.array_equal(s.position, ref.position)
    assert np.array_equal(s.velocity, ref.velocity)
    assert np.array_equal(s.yaw, ref.yaw)
    for j in (0, 7, 40):
        assert np.array_equal(d.sample(1.0 + j * 0.25).position, ref.position[j])
        # Within the snap tolerance (1 ns) -> still the exact grid row.
        assert np.array_equal(d.sample(1.0 + j * 0.25 + 1e-12).position, ref.position[j])
    # A duration that is not a multiple of dt is covered by one more point.
    assert len(tr.discretize(0.25, duration=10.1)) == 42
    with pytest.raises(ConfigError, match="infinite duration"):
        tr.discretize(0.25)
    with pytest.raises(ConfigError):
        tr.discretize(0.0, duration=1.0)


def test_sampled_interpolates_and_holds():
    pos = np.array([[0.0, 0.0, -1.0], [1.0, 2.0, -1.0], [3.0, 2.0, -2.0]])
    d = SampledTrajectory(2.0, 0.5, pos, [0.0, 3.0, -3.0])
    mid = d.sample(2.25)
    np.testing.assert_allclose(mid.position, [0.5, 1.0, -1.0], atol=1e-15)
    # Velocity by finite differences: one-sided at the ends, central inside.
    np.testing.assert_allclose(d.velocities, [[2, 4, 0], [3, 2, -1], [4, 0, -2]])
    # Yaw goes the short way from 3.0 to -3.0 (through pi), not through 0.
    y = d.sample(2.75).yaw
    assert abs(y - (3.0 + 0.5 * (2 * math.pi - 6.0))) < 1e-12
    after = d.sample(10.0)
    np.testing.assert_array_equal(after.position, pos[-1])
    np.testing.assert_array_equal(after.velocity, 0.0)
    assert after.yaw == -3.0 and after.yaw_rate == 0.0
    before = d.sample(0.0)
    np.testing.assert_array_equal(before.position, pos[0])
    np.testing.assert_array_equal(before.velocity, 0.0)
    # At the last grid point itself the stored (non-zero) velocity is returned.
    np.testing.assert_array_equal(d.sample(3.0).velocity, d.velocities[-1])
    single = SampledTrajectory(0.0, 0.1, pos[:1], [0.2])
    np.testing.assert_array_equal(single.sample(5.0).position, pos[0])
    assert single.sample(5.0).yaw == 0.2


def test_sampled_round_trip_and_validation():
    d = Helix().discretize(0.1, duration=3.0)
    d2 = make_trajectory(yaml.safe_load(yaml.safe_dump(d.to_spec())))
    assert isinstance(d2, SampledTrajectory)
    t = np.linspace(-1.0, 4.0, 77)
    a, b = d.sample_many(t), d2.sample_many(t)
    for field in ("position", "velocity", "acceleration", "yaw", "yaw_rate"):
        assert np.array_equal(getattr(a, field), getattr(b, field))
    with pytest.raises(ConfigError, match=r"\(n, 3\)"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ConfigError, match="yaws"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        SampledTrajectory(0.0, 0.1, [[0, 0, np.nan]], [0.0])
    with pytest.raises(ConfigError, match="rows"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 3)), np.zeros(4), velocities=np.zeros((3, 3)))


def test_grid_window_is_sample_many_on_the_grid_or_declines():
    # The MPC preview's shortcut: the stored rows themselves whenever sample_many would
    # return them, None otherwise (off the grid, past either end, a step that is no multiple).
    traj = Circle().discretize(0.01, duration=3.0)
    rng = np.random.default_rng(5)
    taken = 0
    cases = [(k * 0.02, 0.02, 30) for k in range(0, 120)]
    cases += [(float(rng.uniform(-0.1, 3.0)), float(step), 30)
              for step in (0.01, 0.02, 0.015) for _ in range(50)]
    cases += [(0.5 + 3e-10, 0.02, 30), (0.5 + 2e-9, 0.02, 30), (2.8, 0.02, 30), (-0.02, 0.02, 5)]
    for t, step, count in cases:
        rows = traj.grid_window(t, step, count)
        if rows is None:
            continue
        taken += 1
        s = traj.sample_many(t + step * np.arange(1, count + 1))
        for got, want in zip(rows, (s.position, s.velocity, s.acceleration, s.yaw)):
            np.testing.assert_array_equal(got, want)
            assert not got.flags.writeable
    assert taken >= 120
    assert traj.grid_window(0.5 + 2e-9, 0.02, 30) is None        # beyond the snap tolerance
    assert traj.grid_window(2.8, 0.02, 30) is None                 # past the last sample
    assert traj.grid_window(0.5, 0.015, 30) is None                # not a multiple of dt
