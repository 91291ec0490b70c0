"""Verdicts on real in-process runs: a tracking run is ok, the paper configuration with N = 10
flips the vehicle and is lost, and each lost/degraded threshold can trigger."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import evaluate
from quad_mpc.analysis.verdict import (DEGRADED_TILT_DEG, LOST_FINAL_M, classify,
                                       thresholds_text)
from quad_mpc.scenario import Scenario
from quad_mpc.tools.reproduce import variant


def _judge(run):
    res = evaluate(run)
    return classify(run, run.error, res.position - res.reference)


@pytest.fixture(scope="module")
def step_run():
    return closed_loop.run(variant(Scenario.load("step"), "s", "paper", 0.0))


def test_a_tracking_run_is_ok(step_run):
    v = _judge(step_run)
    assert v.level == "ok", v.reasons
    assert v.max_tilt_deg < DEGRADED_TILT_DEG and v.final_error_m < 0.5


def test_the_flipped_vehicle_of_n_10_is_lost():
    run = closed_loop.run(variant(Scenario.load("step"), "n10", "paper", 0.0, {"N": 10}))
    v = _judge(run)
    assert v.level == "lost", v
    assert any("tilt" in r or "error" in r for r in v.reasons)


def test_each_threshold_triggers(step_run):
    tilted = step_run.states.copy()
    tilted[40:45, 6] = np.radians(DEGRADED_TILT_DEG + 5)
    v = _judge(dataclasses.replace(step_run, states=tilted))
    assert v.level == "degraded" and "tilt" in v.reasons[0]
    flipped = step_run.states.copy()
    flipped[40, 7] = np.radians(120)
    assert _judge(dataclasses.replace(step_run, states=flipped)).level == "lost"
    off = step_run.states.copy()
    off[-1, 0] += LOST_FINAL_M + 1
    v = _judge(dataclasses.replace(step_run, states=off))
    assert v.level == "lost" and "final" in " ".join(v.reasons)
    assert classify(step_run, "node exit codes {'sim_node': 1}").level == "lost"
    assert classify(None).level == "lost"
    assert "lost" in thresholds_text() and "degraded" in thresholds_text()
