"""The lockstep step protocol (quad_sim.simulator): grids, measurements, end and failure."""

from __future__ import annotations

import numpy as np
import pytest

from quad_sim.dynamics import hover_input
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.sensor import Sensor
from quad_sim.simulator import Simulator
from quad_sim.state import Q, THETA

MS = 1_000_000


def _sim(duration_ns=100 * MS, noise=0.01, x0=None):
    params = VehicleParams()
    return Simulator(Plant(params), Sensor(noise_std=noise, seed=3),
                     np.zeros(12) if x0 is None else x0, 20 * MS, 10 * MS, duration_ns), params


def test_advance_stops_at_the_next_control_instant_with_its_measurement():
    sim, params = _sim()
    u = hover_input(params)
    first = sim.measure()
    assert first.t_ns == 0 and first.y.shape == (6,)
    step = sim.advance(u)
    assert [p.t_ns for p in step.points] == [10 * MS, 20 * MS]
    assert step.measurement.t_ns == 20 * MS and not step.done and not step.error
    assert np.array_equal(step.points[-1].x, sim.x)


def test_run_ends_on_the_control_instant_at_its_duration_without_measuring():
    sim, params = _sim(duration_ns=50 * MS)   # ends on the first control instant >= 50 ms
    u = hover_input(params)
    measurements = [sim.measure()]
    while True:
        step = sim.advance(u)
        if step.done:
            break
        measurements.append(step.measurement)
    assert step.measurement is None and sim.t_ns == 60 * MS
    assert [m.t_ns for m in measurements] == [0, 20 * MS, 40 * MS]


def test_max_periods_stops_between_control_instants():
    sim, params = _sim()
    step = sim.advance(hover_input(params), max_periods=1)
    assert [p.t_ns for p in step.points] == [10 * MS] and step.measurement is None
    step = sim.advance(hover_input(params), max_periods=1)
    assert step.measurement.t_ns == 20 * MS


def test_leaving_the_model_validity_returns_the_points_before_and_the_error():
    x0 = np.zeros(12)
    x0[THETA] = np.pi / 2 - 2e-6   # pitch just inside the ZYX singularity margin
    x0[Q] = 5.0                 # and pitching up
    sim, params = _sim(x0=x0)
    step = sim.advance(hover_input(params))
    assert "theta" in step.error and step.measurement is None and not step.done
    assert all(p.t_ns < 20 * MS for p in step.points)


def test_same_seed_same_run_bit_for_bit():
    runs = []
    for _ in range(2):
        sim, params = _sim()
        ys = [sim.measure().y]
        u = hover_input(params) + 0.01
        while (step := sim.advance(u)).measurement is not None:
            ys.append(step.measurement.y)
        runs.append(np.concatenate(ys))
    assert np.array_equal(runs[0], runs[1]) and runs[0].size == 5 * 6


@pytest.mark.parametrize("ts, out, x0, match", [
    (20 * MS, 15 * MS, np.zeros(12), "must divide"),
    (0, 10 * MS, np.zeros(12), "> 0"),
    (20 * MS, 10 * MS, np.zeros(11), "12 values"),
])
def test_bad_configuration_is_a_config_error(ts, out, x0, match):
    with pytest.raises(ConfigError, match=match):
        Simulator(Plant(VehicleParams()), Sensor(), x0, ts, out)
