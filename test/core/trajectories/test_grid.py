"""Tests of quad_mpc.trajectories.grid: the grid of sampled references and its length."""

from __future__ import annotations

import numpy as np
import pytest

from quad_mpc.scenario import Scenario
from quad_mpc.trajectories import MAX_GRID_POINTS, grid_size, reference_duration
from quad_mpc.trajectories.grid import grid_times
from quad_sim.errors import ConfigError


@pytest.mark.parametrize("span,dt,n", [(0.0, 0.1, 1), (10.0, 0.1, 101), (10.0, 0.25, 41),
                                       (10.1, 0.25, 42), (0.3, 0.1, 4), (0.3000001, 0.1, 5),
                                       (1e-12, 0.1, 1)])
def test_grid_size_covers_the_span_without_an_extra_point(span, dt, n):
    assert grid_size(span, dt) == n
    t = grid_times(2.0, dt, span)
    assert t.size == n and t[-1] >= 2.0 + span - 1e-9 * dt
    np.testing.assert_array_equal(t, 2.0 + np.arange(n) * dt)


def test_grid_times_refuses_huge_grids():
    with pytest.raises(ConfigError, match=f"at most {MAX_GRID_POINTS}"):
        grid_times(0.0, 1e-3, MAX_GRID_POINTS * 1e-3)


def test_reference_duration_is_the_run_plus_n_plus_two_periods():
    assert reference_duration(30.0, 20, 0.1) == 30.0 + 22 * 0.1


def test_scenario_reference_covers_the_run_plus_the_horizon():
    sc = Scenario.from_mapping({"name": "t", "duration": 3.0,
                                "trajectory": {"type": "circle"}})
    cfg = sc.mpc_config()
    ref = sc.build_reference()
    span = reference_duration(sc.duration, cfg.N, cfg.Ts)
    assert len(ref) == grid_size(span, sc.reference_dt)
    assert ref.times[-1] >= sc.duration + cfg.N * cfg.Ts
