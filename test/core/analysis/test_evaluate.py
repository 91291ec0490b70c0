"""quad_mpc.analysis.evaluate: the figures of synthetic bags, computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc import analysis, metrics
from quad_mpc.trajectories import SampledTrajectory
from synthetic_runs import DT_NS, NS, OFFSET, REF_DT, REF_POS, STATE_NS, analytic_reference, \
    reference_msg, write_run


def test_constant_offset_gives_hand_computed_rmse(offset_bag):
    result = analysis.compute(offset_bag)
    data = result.to_json()
    t = STATE_NS * 1e-9
    ref = analytic_reference(t)
    for i, axis in enumerate("xyz"):
        m = data["tracking"][axis]
        assert m["rmse"] == pytest.approx(abs(OFFSET[i]), rel=1e-9)
        assert m["max_abs_error"] == pytest.approx(abs(OFFSET[i]), rel=1e-9)
        assert m["mean_error"] == pytest.approx(OFFSET[i], rel=1e-9)
        if axis != "y":  # the y reference is 0: checked below
            rms = math.sqrt(np.mean(ref[:, i] ** 2))
            assert m["nrmse_rms_pct"] == pytest.approx(100 * abs(OFFSET[i]) / rms, rel=1e-9)
    assert data["tracking"]["x"]["nrmse_range_pct"] == pytest.approx(100 * 0.1 / 5.0)
    assert data["tracking"]["y"]["nrmse_rms_pct"] is None  # reference y is 0: n/a
    assert data["tracking"]["z"]["nrmse_range_pct"] is None  # constant altitude: n/a
    assert data["tracking"]["xyz"]["rmse"] == pytest.approx(np.linalg.norm(OFFSET))
    assert data["window"]["samples"] == 1200 and data["window"]["t_last"] == 11.99
    assert data["duration"]["sim"] == pytest.approx(11.99)
    assert data["reference"] == {"messages": 1, "revisions_used": [1], "name": "line"}
    # x is not constant -> no step figures; y and z are constant but start off by >= 1 cm
    assert data["step"]["x"] is None
    assert data["step"]["z"]["step_size"] == pytest.approx(-0.3)
    assert data["step"]["z"]["settling_time"] is None  # never gets there
    assert not result.truncated and data["warnings"] == []
    assert data["run_config"]["scenario"] == "line"


def test_controls_and_solver_figures(offset_bag):
    data = analysis.compute(offset_bag).to_json()
    c = data["control"]
    assert c["samples"] == 1200 and c["bounds"]["source"] == "run_config"
    assert c["bounds"]["upper"] == [12.0, 20.0, 20.0, 1.0]
    assert c["u1"]["at_upper_fraction"] == pytest.approx(0.1)
    assert c["u1"]["at_lower_fraction"] == 0.0 and c["u1"]["outside_fraction"] == 0.0
    assert c["u2"]["rms"] == pytest.approx(0.5) and c["u4"]["max_abs"] == pytest.approx(0.01)
    # effort of u2 = integral |0.5 - 0| dt over 11.99 s (zero-order hold)
    assert c["u2"]["effort"] == pytest.approx(0.5 * 11.99)
    s = data["solver"]
    assert s["n"] == 1200
    assert s["status_counts"] == {"solved": 900, "maximum iterations reached": 300}
    assert s["mode_counts"] == {"mpc": 900, "fallback_lqr": 300}
    assert s["fallback_count"] == 300 and s["fallback_fraction"] == pytest.approx(0.25)
    assert s["solve_time"]["max"] == pytest.approx(5e-3)
    assert s["solve_time"]["p50"] == pytest.approx(3e-3)
    assert s["clipped_count"] == 120 and s["iterations"]["max"] == 6
    assert s["totals"] == {"solver_failures": 1199 // 4, "fallbacks": 1200 // 4,
                           "rejected_inputs": 0}


def test_identical_to_the_in_process_computation(offset_bag):
    """The bag path evaluates the reference exactly like the in-process path would."""
    result = analysis.compute(offset_bag, start=1.0, end=9.0)
    t = STATE_NS * 1e-9
    positions = analytic_reference(t) + OFFSET
    traj = SampledTrajectory(0.0, REF_DT, REF_POS, np.zeros(101))
    ref = traj.sample_many(t).position
    sel = (t >= 1.0) & (t <= 9.0)
    expected = metrics.tracking_metrics(t[sel], positions[sel], ref[sel])
    assert result.to_json()["tracking"] == expected
    assert np.array_equal(result.reference, ref[sel])
    assert np.array_equal(analysis.reference_at(STATE_NS, traj, 0), ref)
    assert result.to_json()["window"]["samples"] == int(np.count_nonzero(sel))


def test_settling_time_and_overshoot_of_a_setpoint_step(tmp_path):
    tau_c = 0.5  # first-order response time constant [s]
    t = STATE_NS * 1e-9
    target = np.array([1.0, 0.0, -4.0])
    y0 = np.array([0.0, 0.0, 0.0])
    positions = target + (y0 - target) * np.exp(-t / tau_c)[:, None]
    # x overshoots: 1 - exp(-t/tau) (1 + 2 sin ...) style is hard to settle by hand; instead an
    # explicit overshoot on x: + 0.2 * t exp(1 - t) peaks at t = 1 s with 0.2
    positions[:, 0] += 0.2 * t * np.exp(1.0 - t)
    ref = np.tile(target, (2, 1))
    bag = write_run(tmp_path / "step", STATE_NS, positions, [reference_msg(0, ref, 1.0)])
    data = analysis.compute(bag).to_json()
    z = data["step"]["z"]
    assert z["step_size"] == pytest.approx(-4.0) and z["overshoot_pct"] == 0.0
    # |e| = 4 exp(-t/tau) <= 0.02 * 4  <=>  t >= tau ln 50 (sampled every 10 ms, interpolated)
    assert z["settling_time"] == pytest.approx(tau_c * math.log(50.0), abs=1e-3)
    x = data["step"]["x"]
    s = 1.0 - np.exp(-t / tau_c) + 0.2 * t * np.exp(1.0 - t)
    assert x["overshoot_pct"] == pytest.approx(100 * (s.max() - 1.0))
    assert data["step"]["y"] is None  # y starts on its reference: no step
    assert data["control"] is None and data["solver"] is None
    assert any("no /quad/control" in w for w in data["warnings"])


def test_latest_effective_revision_is_used(tmp_path):
    state_ns = np.arange(1000) * DT_NS  # 0 .. 9.99 s
    positions = np.zeros((1000, 3))
    zero = np.zeros((2, 3))
    shifted = zero + [0.0, 1.0, 0.0]
    refs = [reference_msg(1, zero, 1.0),
            reference_msg(2, shifted, 1.0, effective=5.0),
            # a lower revision published later never replaces revision 2
            reference_msg(0, zero + [0.0, 7.0, 0.0], 1.0)]
    bag = write_run(tmp_path / "revs", state_ns, positions, refs)
    data = analysis.compute(bag).to_json()
    assert data["tracking"]["y"]["rmse"] == pytest.approx(math.sqrt(0.5))
    assert data["tracking"]["x"]["rmse"] == 0.0
    assert data["reference"]["revisions_used"] == [1, 2]
    # revision effective only from 5 s in a bag whose reference starts at 2 s of ROS time
    late = [reference_msg(4, shifted, 1.0, start_ns=2 * NS)]
    data = analysis.compute(write_run(tmp_path / "late", state_ns, positions, late)).to_json()
    assert data["window"]["samples"] == 800 and data["window"]["t_first"] == 2.0
    assert data["window"]["samples_without_reference"] == 200


def test_in_process_run_data_is_evaluated_as_a_bag_would_be():
    """closed_loop.run returns a RunData; evaluate gives its tracking figures exactly (the
    bag of the same scenario gives the same ones: test/e2e/test_reproduce.py)."""
    from quad_mpc import closed_loop
    from quad_mpc.scenario import Scenario
    from quad_mpc.tools import reproduce

    scenario = reproduce._variant(Scenario.load("step"), "step_short", "fast", 0.1,
                                  duration=1.0)
    run = closed_loop.run(scenario)
    result = analysis.evaluate(run)
    data = result.to_json()
    reference = run.reference.sample_many(run.t).position
    assert data["tracking"] == metrics.tracking_metrics(run.t, run.states[:, 0:3], reference)
    assert np.array_equal(result.reference, reference)
    assert data["window"]["samples"] == run.t.size
    assert data["control"]["samples"] == scenario.n_steps
    assert data["control"]["bounds"]["source"] == "vehicle"
    assert data["solver"]["n"] == scenario.n_steps and "mode_counts" not in data["solver"]
    assert data["step"]["x"] is not None and data["warnings"] == []
