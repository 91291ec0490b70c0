"""Tests of quad_mpc.trajectories.base (and the analytic machinery): the interface every family
shares -- derivatives, holds, sample vs sample_many."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.trajectories import Circle
from quad_sim.errors import ConfigError

from .cases import active_times, analytic_cases


@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_derivatives_match_finite_differences(tr):
    t = active_times(tr)
    h = 1e-4
    m, p = tr.sample_many(t - h), tr.sample_many(t + h)
    s = tr.sample_many(t)
    np.testing.assert_allclose(s.velocity, (p.position - m.position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.acceleration, (p.velocity - m.velocity) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.yaw_rate, (p.yaw - m.yaw) / (2 * h), atol=1e-6)
    # Second derivative of position directly, to catch a consistent error in velocity too.
    fd2 = (p.position - 2 * s.position + m.position) / h ** 2
    np.testing.assert_allclose(s.acceleration, fd2, atol=1e-4)


@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_sample_and_sample_many_agree(tr):
    t = np.concatenate([active_times(tr, 15), [tr.t0 - 1.0, tr.t0, tr.t0 + 1e3]])
    many = tr.sample_many(t)
    for k, tk in enumerate(t):
        one = tr.sample(float(tk))
        assert np.array_equal(one.position, many.position[k])
        assert np.array_equal(one.velocity, many.velocity[k])
        assert np.array_equal(one.acceleration, many.acceleration[k])
        assert one.yaw == many.yaw[k] and one.yaw_rate == many.yaw_rate[k]
    assert len(many) == t.size
    x = many.state_reference()
    assert x.shape == (t.size, 12)
    np.testing.assert_array_equal(x[:, 3:6], many.velocity)


@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_hold_before_start_and_after_end(tr):
    before = tr.sample(tr.t0 - 5.0)
    start = tr.sample(tr.t0 + (tr._window()[0]))
    np.testing.assert_array_equal(before.position, start.position)
    assert before.yaw == start.yaw
    np.testing.assert_array_equal(before.velocity, 0.0)
    np.testing.assert_array_equal(before.acceleration, 0.0)
    assert before.yaw_rate == 0.0
    if math.isfinite(tr.duration):
        end = tr.sample(tr.t0 + tr.duration)
        late = tr.sample(tr.t0 + tr.duration + 7.0)
        np.testing.assert_array_equal(late.position, end.position)
        np.testing.assert_array_equal(late.velocity, 0.0)
        assert late.yaw_rate == 0.0


def test_sample_rejects_bad_times():
    with pytest.raises(ConfigError):
        Circle().sample(float("nan"))
    with pytest.raises(ConfigError):
        Circle().sample_many(np.zeros((2, 2)))
