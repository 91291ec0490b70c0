"""The DAQP backend (mpc.solver: daqp): the same QP as OSQP's, condensed, same ladder."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_mpc.mpc import MpcConfig, MpcStatus
from quad_mpc.mpc.dense import MAX_DENSE_HORIZON
from quad_sim.errors import ConfigError

from .support import FAST, LOWER, PAPER, PARAMS, UPPER, Hold, controller

# OSQP solved to rounding: the reference the exact active-set solution must meet.
TIGHT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, scaling=10)


def pair(cfg, **changes):
    """(tight OSQP, DAQP) controllers for cfg with ``changes``, bounded by iterations only."""
    osqp_ctrl = controller(dataclasses.replace(cfg, **changes, **TIGHT, solver="osqp"))
    daqp_ctrl = controller(dataclasses.replace(cfg, **changes, solver="daqp"))
    for c in (osqp_ctrl, daqp_ctrl):
        c.set_deterministic(True)
    return osqp_ctrl, daqp_ctrl


def assert_same_step(a, b, tol=1e-6):
    assert a.status == b.status == MpcStatus.OK
    np.testing.assert_allclose(b.u, a.u, atol=tol)
    np.testing.assert_allclose(b.predicted_states, a.predicted_states, atol=1e-5)
    assert b.cost == pytest.approx(a.cost, rel=1e-7, abs=1e-6)
    assert b.soft_violation == pytest.approx(a.soft_violation, abs=1e-6)


@pytest.mark.parametrize("cfg", [FAST, PAPER], ids=["fast", "paper"])
def test_same_first_move_as_osqp_on_a_set_of_states(cfg):
    rng = np.random.default_rng(3)
    osqp_ctrl, daqp_ctrl = pair(cfg)
    for _ in range(8):
        x = np.zeros(12)
        x[0:3] = rng.uniform(-3.0, 3.0, 3)
        x[3:6] = rng.uniform(-1.0, 1.0, 3)
        x[6:9] = rng.uniform(-0.2, 0.2, 3)
        x[9:12] = rng.uniform(-0.3, 0.3, 3)
        ref = Hold(rng.uniform(-4.0, 4.0, 3) + [0.0, 0.0, -5.0], yaw=rng.uniform(-0.5, 0.5))
        d = rng.uniform(-0.2, 0.2, 4)
        for c in (osqp_ctrl, daqp_ctrl):
            c.reset()
        assert_same_step(osqp_ctrl.update(0.0, x, ref, d, "input"),
                         daqp_ctrl.update(0.0, x, ref, d, "input"))


def test_soft_limits_active_give_the_same_violation():
    # Tilt limits of 0.05 rad cannot be met on an 8 m step: both pay the L1 penalty alike.
    osqp_ctrl, daqp_ctrl = pair(FAST, soft_limits={"phi": [-0.05, 0.05],
                                                   "theta": [-0.05, 0.05]})
    ref = Hold((8.0, 5.0, -5.0))
    a, b = osqp_ctrl.update(0.0, np.zeros(12), ref), daqp_ctrl.update(0.0, np.zeros(12), ref)
    assert b.soft_violation > 0.1
    assert b.solver_status == "solved (soft limits violated)"
    assert_same_step(a, b)


def test_one_sided_soft_limit_and_motor_constraints_match_osqp():
    for changes in ({"soft_limits": {"vz": [None, 0.2]}},
                    {"motor_constraints": True}):
        osqp_ctrl, daqp_ctrl = pair(FAST, **changes)
        ref = Hold((0.0, 0.0, -30.0) if "motor_constraints" in changes else (8.0, 5.0, 5.0))
        assert_same_step(osqp_ctrl.update(0.0, np.zeros(12), ref),
                         daqp_ctrl.update(0.0, np.zeros(12), ref))


def test_closed_loop_follows_osqp():
    # Warm-started from the previous working set every step, the active-set solution stays
    # the tight OSQP one along a closed loop (same applied input fed back to both).
    osqp_ctrl, daqp_ctrl = pair(FAST)
    ref = Hold((3.0, 2.0, -5.0), yaw=0.5)
    x = np.zeros(12)
    from quad_sim.plant import Plant
    plant = Plant(PARAMS, dt_internal=FAST.Ts / 10)
    for k in range(40):
        a = osqp_ctrl.update(k * FAST.Ts, x, ref)
        b = daqp_ctrl.update(k * FAST.Ts, x, ref)
        np.testing.assert_allclose(b.u, a.u, atol=1e-6)
        x = plant.step(x, a.u, FAST.Ts)


def test_failed_solve_falls_back_like_osqp():
    ctrl = controller(dataclasses.replace(FAST, solver="daqp", max_iter=1))
    res = ctrl.update(0.0, np.zeros(12), Hold((3.0, 2.0, -5.0)))
    assert res.status == MpcStatus.FALLBACK_LQR and res.fallback
    assert res.solver_status == "maximum iterations reached"
    assert math.isnan(res.cost)
    assert np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
    assert res.u[0] > PARAMS.hover_thrust


def test_fallback_ladder_shifted_plan_then_lqr_then_recovery():
    cfg = dataclasses.replace(PAPER, fallback_steps=3, solver="daqp")
    ctrl = controller(cfg)
    ref, x = Hold((3.0, 2.0, -5.0)), np.zeros(12)
    good = ctrl.update(0.0, x, ref)
    assert good.status == MpcStatus.OK and good.solver_status == "solved"
    ctrl.update_solver_settings(max_iter=1)
    # A far descent takes the thrust to zero: a new working set, more than one iteration.
    ref = Hold((0.0, 0.0, 50.0))
    statuses = [ctrl.update(0.25 * k, x, ref).status for k in range(1, 6)]
    assert statuses == [MpcStatus.SHIFTED_PLAN] * 3 + [MpcStatus.FALLBACK_LQR] * 2
    ctrl.update_solver_settings(max_iter=4000)
    assert ctrl.update(1.5, x, ref).status == MpcStatus.OK


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_data_beyond_range_is_a_failed_solve(solver):
    # A finite but absurd disturbance estimate: both backends refuse the same step.
    ctrl = controller(dataclasses.replace(FAST, solver=solver))
    res = ctrl.update(0.0, np.zeros(12), Hold((0.0, 0.0, -1.0)), np.array([1e31, 0, 0, 0]),
                      "input")
    assert res.status == MpcStatus.FALLBACK_LQR and "beyond" in res.solver_status
    assert np.all(np.isfinite(res.u))


def test_unconstrained_step_skips_daqp_and_constrained_step_uses_it():
    osqp_ctrl, daqp_ctrl = pair(FAST)
    near, far = Hold((0.2, 0.1, -0.2)), Hold((0.0, 0.0, 50.0))
    small = daqp_ctrl.update(0.0, np.zeros(12), near)
    assert small.iterations == 0 and small.solver_status == "solved"
    assert_same_step(osqp_ctrl.update(0.0, np.zeros(12), near), small)
    big = daqp_ctrl.update(0.02, np.zeros(12), far)
    assert big.iterations > 0 and big.u[0] == pytest.approx(LOWER[0], abs=1e-9)
    assert_same_step(osqp_ctrl.update(0.02, np.zeros(12), far), big)


def test_statuses_and_reset():
    ctrl = controller(dataclasses.replace(FAST, solver="daqp"))
    held = ctrl.update(0.0, np.zeros(12), None)
    assert held.status == MpcStatus.NO_REFERENCE and held.solver_status == "solved"
    first = ctrl.update(0.02, np.zeros(12), Hold((1.0, 0.0, -2.0)))
    assert first.iterations >= 1 and first.solve_time > 0.0 and math.isfinite(first.cost)
    ctrl.reset()
    again = ctrl.update(0.0, np.zeros(12), None)
    np.testing.assert_array_equal(again.u, held.u)


def test_config_and_settings_are_checked():
    with pytest.raises(ConfigError, match="mpc.solver: must be .osqp. or .daqp."):
        MpcConfig(solver="qpoases")
    with pytest.raises(ConfigError, match="N <="):
        controller(dataclasses.replace(FAST, solver="daqp", N=MAX_DENSE_HORIZON + 1))
    ctrl = controller(dataclasses.replace(FAST, solver="daqp"))
    for bad in ({"time_limit": 1.0}, {"time_limit": "soon"}, {"rho": 0.1}, {"max_iter": 0}):
        with pytest.raises(ConfigError):
            ctrl.update_solver_settings(**bad)


@pytest.mark.parametrize("changes", [{}, {"soft_limits": {"phi": [-0.05, 0.05],
                                                          "theta": [-0.05, 0.05]}},
                                     {"soft_limits": {"x": [-1.0, 2.0], "vz": [None, 0.2]},
                                      "yaw_frame_threshold": 0.0},
                                     {"motor_constraints": True}, {"M": 5}],
                         ids=["fast", "tilt", "position", "motor", "blocked"])
def test_step_from_the_controllers_data_equals_the_qp_vectors_path(changes):
    # solve_step (maps from theta) against set_step + load + solve (the QP vectors), the same
    # DAQP; a closed loop of unconstrained and constrained steps, with a disturbance.
    cfg = dataclasses.replace(FAST, solver="daqp", **changes)
    direct, vectors = controller(cfg), controller(cfg)
    vectors._direct = False
    from quad_sim.plant import Plant
    plant = Plant(PARAMS, dt_internal=FAST.Ts / 10)
    x, d = np.zeros(12), np.array([0.1, -0.05, 0.02, 0.01])
    constrained = 0
    for k in range(30):
        ref = Hold((3.0, 2.0, -5.0) if k < 15 else (-1.0, 0.5, 2.0), yaw=0.3)
        a = vectors.update(k * FAST.Ts, x, ref, d, "input")
        b = direct.update(k * FAST.Ts, x, ref, d, "input")
        assert (a.status, a.solver_status, a.iterations) == (b.status, b.solver_status,
                                                             b.iterations)
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.predicted_states, a.predicted_states, rtol=0, atol=1e-8)
        assert b.cost == pytest.approx(a.cost, rel=1e-9, abs=1e-9)
        assert b.soft_violation == pytest.approx(a.soft_violation, abs=1e-9)
        constrained += a.iterations > 0
        x = plant.step(x, a.u, FAST.Ts)
    assert constrained > 0
    # The cost's constant by its block structure equals the plain quadratic form.
    solver = direct._solver
    theta = np.random.default_rng(1).normal(size=solver._theta.size)
    full = float(theta @ (solver._cost_map @ theta))
    assert solver._theta_cost(theta) == pytest.approx(full, rel=1e-12)
