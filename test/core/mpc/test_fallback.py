"""The fallback ladder: shifted plan, LQR, recovery, final clip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mpc.mpc import MpcStatus

from .support import FAST, LOWER, PAPER, PARAMS, UPPER, Hold, controller

def test_iteration_starved_solver_falls_back_to_lqr_without_a_plan():
    cfg = dataclasses.replace(FAST, max_iter=1)
    ctrl = controller(cfg)
    res = ctrl.update(0.0, np.zeros(12), Hold((3.0, 2.0, -5.0)))
    assert res.status == MpcStatus.FALLBACK_LQR and res.status != 0 and res.fallback
    assert "maximum iterations" in res.solver_status
    assert math.isnan(res.cost)
    assert np.all(np.isfinite(res.u)) and np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
    assert res.predicted_states.shape == (cfg.N + 1, 12)
    assert res.predicted_inputs.shape == (cfg.N, 4)
    # The LQR pushes towards the reference: more thrust to climb.
    assert res.u[0] > PARAMS.hover_thrust


def test_fallback_ladder_shifted_plan_then_lqr_then_recovery():
    cfg = dataclasses.replace(PAPER, fallback_steps=3)
    ctrl = controller(cfg)
    ref = Hold((3.0, 2.0, -5.0))
    x = np.zeros(12)
    good = ctrl.update(0.0, x, ref)
    assert good.status == MpcStatus.OK and not good.fallback
    ctrl.update_solver_settings(max_iter=1)
    statuses = []
    for k in range(1, 6):
        res = ctrl.update(0.25 * k, x, ref)
        statuses.append(res.status)
        assert res.fallback and res.status != 0
        assert np.all(np.isfinite(res.u)) and np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
        if res.status == MpcStatus.SHIFTED_PLAN:
            np.testing.assert_allclose(res.u, np.clip(good.predicted_inputs[k], LOWER, UPPER))
    assert statuses == [MpcStatus.SHIFTED_PLAN] * 3 + [MpcStatus.FALLBACK_LQR] * 2
    ctrl.update_solver_settings(max_iter=4000)
    assert ctrl.update(1.5, x, ref).status == MpcStatus.OK


def test_final_clip_is_reported():
    # The LQR fallback is not bounded by construction: a far reference makes it ask for more
    # thrust than the motors have, and the final clip says so.
    ctrl = controller(dataclasses.replace(PAPER, max_iter=1))
    res = ctrl.update(0.0, np.zeros(12), Hold((0.0, 0.0, -1000.0)))
    assert res.status == MpcStatus.FALLBACK_LQR
    assert res.clipped and res.clip_amount > 1.0
    assert res.u[0] == UPPER[0]
    assert np.all(res.predicted_inputs[1:] <= UPPER) and np.all(res.predicted_inputs >= LOWER)
