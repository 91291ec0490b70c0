"""Tests of quad_mpc.metrics against hand-computed values on small synthetic arrays."""

import math

import numpy as np
import pytest

from quad_mpc.metrics import (control_metrics, control_norm, solver_metrics, step_metrics,
                              tracking_metrics)
from quad_sim.errors import ConfigError


# ---------------------------------------------------------------------------- tracking
def test_constant_offset():
    t = np.arange(101) * 0.1
    ref = np.column_stack([np.sin(t), 2.0 + 0.0 * t, np.full_like(t, -4.0)])
    m = tracking_metrics(t, ref + 0.1, ref)
    for axis in "xyz":
        assert m[axis]["rmse"] == pytest.approx(0.1, rel=1e-12)
        assert m[axis]["max_abs_error"] == pytest.approx(0.1, rel=1e-12)
        assert m[axis]["mean_error"] == pytest.approx(0.1, rel=1e-12)
    assert m["y"]["nrmse_rms_pct"] == pytest.approx(5.0)       # 0.1 / 2
    assert m["z"]["nrmse_rms_pct"] == pytest.approx(2.5)       # 0.1 / 4
    assert m["y"]["nrmse_range_pct"] is None                   # constant reference: n/a
    assert m["z"]["nrmse_range_pct"] is None
    assert m["xyz"]["rmse"] == pytest.approx(0.1 * math.sqrt(3))


def test_sinusoid_normalisations_and_window():
    t = np.linspace(0.0, 2 * np.pi, 2001)[:-1]                 # whole periods
    ref = np.column_stack([np.sin(t), np.cos(t), np.zeros_like(t)])
    err = np.column_stack([0.2 * np.sin(3 * t), np.zeros_like(t), 0.05 * np.ones_like(t)])
    m = tracking_metrics(t, ref + err, ref)
    assert m["x"]["rmse"] == pytest.approx(0.2 / math.sqrt(2), rel=1e-9)
    assert m["x"]["nrmse_rms_pct"] == pytest.approx(20.0, rel=1e-9)    # / (1/sqrt 2)
    assert m["x"]["nrmse_range_pct"] == pytest.approx(100 * 0.2 / math.sqrt(2) / 2, rel=1e-6)
    assert m["y"]["rmse"] == 0.0 and m["y"]["nrmse_rms_pct"] == 0.0
    assert m["z"]["nrmse_rms_pct"] is None                     # zero reference
    w = tracking_metrics(t, ref + err, ref, t_start=3.0, t_end=3.5)
    sel = (t >= 3.0) & (t <= 3.5)
    assert w["x"]["max_abs_error"] == pytest.approx(np.max(np.abs(err[sel, 0])))


@pytest.mark.parametrize("args, match", [
    ((np.array([]), np.zeros((0, 3)), np.zeros((0, 3))), "empty"),
    ((np.arange(3.0), np.zeros((4, 3)), np.zeros((3, 3))), "4 samples but the time array has 3"),
    ((np.arange(3.0), np.zeros((3, 2)), np.zeros((3, 2))), r"shape \(n, 3\)"),
    ((np.arange(3.0), np.full((3, 3), np.nan), np.zeros((3, 3))), "NaN"),
    ((np.array([0.0, 1.0, 1.0]), np.zeros((3, 3)), np.zeros((3, 3))), "strictly increasing"),
])
def test_tracking_bad_input(args, match):
    with pytest.raises(ConfigError, match=match):
        tracking_metrics(*args)
    with pytest.raises(ConfigError, match="no samples in the window"):
        tracking_metrics(np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 3)), t_start=10.0)


# ---------------------------------------------------------------------------- step
@pytest.mark.parametrize("y0, target", [(0.0, 1.0), (2.0, -3.0)])
def test_first_order_step(y0, target):
    tau, dt = 2.0, 0.01
    t = np.arange(0.0, 30.0, dt)
    y = target + (y0 - target) * np.exp(-t / tau)
    m = step_metrics(t, y, target=target, y0=y0)
    assert abs(m["settling_time"] - (-tau * math.log(0.02))) < dt
    assert abs(m["rise_time"] - tau * math.log(9.0)) < dt
    assert m["overshoot_pct"] == 0.0 and m["peak_time"] is None
    assert m["step_size"] == target - y0
    assert abs(m["steady_state_error"]) < 1e-5
    # Interpolation makes it much better than one grid step in practice.
    assert abs(m["settling_time"] - (-tau * math.log(0.02))) < 1e-3
    # A 5 % band settles earlier: -tau ln 0.05.
    m5 = step_metrics(t, y, target=target, y0=y0, settle_band=0.05)
    assert abs(m5["settling_time"] - (-tau * math.log(0.05))) < dt


def test_second_order_overshoot_and_t_step():
    zeta, wn, dt = 0.3, 2.0, 0.001
    t = np.arange(0.0, 20.0, dt)
    wd = wn * math.sqrt(1 - zeta ** 2)
    resp = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                         * np.sin(wd * t))
    # Shift by 5 s with a constant 0 before the step at t_step = 5.
    tt = np.concatenate([np.arange(0.0, 5.0, dt), 5.0 + t])
    y = np.concatenate([np.zeros(int(round(5.0 / dt))), resp])
    m = step_metrics(tt, y, target=1.0, y0=0.0, t_step=5.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert m["overshoot_pct"] == pytest.approx(expected, abs=1e-3)
    assert m["peak_time"] == pytest.approx(math.pi / wd, abs=dt)
    assert m["settling_time"] is not None and 0 < m["settling_time"] < 20.0
    # From the last sample outside the band on, it stays inside.
    after = 5.0 + m["settling_time"]
    assert np.all(np.abs(y[tt > after + dt] - 1.0) <= 0.02)
    assert np.any(np.abs(y[(tt > after - 0.2) & (tt < after)] - 1.0) > 0.02)


def test_step_never_settles_or_always_inside():
    t = np.arange(0.0, 10.0, 0.1)
    m = step_metrics(t, 0.5 * np.ones_like(t), target=1.0, y0=0.0)
    assert m["settling_time"] is None and m["rise_time"] is None
    m = step_metrics(t, np.ones_like(t), target=1.0, y0=0.0)
    assert m["settling_time"] == 0.0 and m["rise_time"] == 0.0
    with pytest.raises(ConfigError, match="size zero"):
        step_metrics(t, np.ones_like(t), target=1.0, y0=1.0)
    with pytest.raises(ConfigError, match="settle_band"):
        step_metrics(t, np.ones_like(t), target=1.0, y0=0.0, settle_band=0.0)
    with pytest.raises(ConfigError, match="NaN"):
        step_metrics(t, np.full_like(t, np.nan), target=1.0, y0=0.0)


# ---------------------------------------------------------------------------- control
LOWER = np.array([0.0, -22.5, -22.5, -1.08])
UPPER = np.array([90.0, 22.5, 22.5, 1.08])
HOVER = np.array([0.65 * 9.81, 0.0, 0.0, 0.0])


def test_control_metrics_hand_values():
    t = np.arange(11) * 1.0                                    # 10 s of ZOH intervals
    u = np.tile(HOVER, (11, 1))
    u[:, 0] += 1.0                                             # 1 N above hover all the time
    u[:5, 1] = 22.5                                            # u2 at its upper bound 5 of 11
    u[3, 3] = -1.2                                             # u4 outside once
    m = control_metrics(t, u, LOWER, UPPER, u_hover=HOVER)
    assert m["u1"]["effort"] == pytest.approx(10.0)
    assert m["u1"]["rms_deviation"] == pytest.approx(1.0)
    assert m["u1"]["rms"] == pytest.approx(HOVER[0] + 1.0)
    assert m["u2"]["effort"] == pytest.approx(5 * 22.5)
    assert m["u2"]["at_upper_fraction"] == pytest.approx(5 / 11)
    assert m["u2"]["at_lower_fraction"] == 0.0
    assert m["u4"]["at_lower_fraction"] == pytest.approx(1 / 11)
    assert m["u4"]["outside_fraction"] == pytest.approx(1 / 11)
    assert m["u3"]["effort"] == 0.0 and m["u3"]["outside_fraction"] == 0.0
    un = control_norm(u)
    assert un.shape == (11,)
    assert un[10] == pytest.approx(HOVER[0] + 1.0)
    assert m["norm"]["max"] == pytest.approx(np.max(un))
    assert m["norm"]["integral"] == pytest.approx(np.sum(un[:-1]))
    # Default u_hover = 0: effort is the integral of |u|.
    m0 = control_metrics(t, u, LOWER, UPPER)
    assert m0["u1"]["effort"] == pytest.approx(10 * (HOVER[0] + 1.0))


def test_control_bad_input():
    t = np.arange(3.0)
    with pytest.raises(ConfigError, match="lower < upper"):
        control_metrics(t, np.zeros((3, 4)), UPPER, LOWER)
    with pytest.raises(ConfigError, match=r"shape \(n, 4\)"):
        control_metrics(t, np.zeros((3, 3)), LOWER, UPPER)
    with pytest.raises(ConfigError, match="shape"):
        control_metrics(t, np.zeros((3, 4)), LOWER[:3], UPPER)
    inf = control_metrics(t, np.zeros((3, 4)), np.full(4, -np.inf), np.full(4, np.inf))
    assert inf["u1"]["at_upper_fraction"] == 0.0 and inf["u1"]["outside_fraction"] == 0.0


# ---------------------------------------------------------------------------- solver
def test_solver_metrics():
    times = np.arange(1, 101) * 1e-3                           # 1..100 ms
    statuses = ["solved"] * 97 + ["maximum iterations reached"] * 2 + [np.int64(-2)]
    fb = [False] * 97 + [True] * 3
    m = solver_metrics(statuses, times, fb)
    assert m["n"] == 100
    assert m["status_counts"] == {"solved": 97, "maximum iterations reached": 2, "-2": 1}
    assert m["solve_time"]["p50"] == pytest.approx(50.5e-3)
    assert m["solve_time"]["p99"] == pytest.approx(99.01e-3)
    assert m["solve_time"]["max"] == pytest.approx(0.1)
    assert m["fallback_count"] == 3 and m["fallback_fraction"] == pytest.approx(0.03)
    assert solver_metrics(statuses, times, 4)["fallback_count"] == 4
    assert solver_metrics(statuses, times)["fallback_count"] == 0
    with pytest.raises(ConfigError, match="empty"):
        solver_metrics([], [])
    with pytest.raises(ConfigError, match="99 samples"):
        solver_metrics(statuses, times[:99])
    with pytest.raises(ConfigError, match=">= 0"):
        solver_metrics(["solved"], [-1.0])
    with pytest.raises(ConfigError, match="NaN"):
        solver_metrics(["solved"], [np.nan])
