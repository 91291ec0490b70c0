"""In-process closed loop: nonlinear plant + Kalman estimator + MPC (no ROS).

Loop order (as everywhere in the project): at t_k measure, ``est.update(u_prev, y)``,
``ctrl.update(t_k, x_hat, ref, d_hat, model)``, then hold u over [t_k, t_k + Ts].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_mpc.estimator import EstimatorConfig, KalmanEstimator, PassThroughEstimator
from quad_mpc.linearization import hover_model
from quad_mpc.metrics import tracking_metrics
from quad_mpc.mpc import MpcConfig, MpcController, MpcStatus
from quad_mpc.trajectories import Circle, Setpoint
from quad_sim.disturbances import make_input_disturbance
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.sensor import Sensor
from quad_sim.state import PHI, THETA

PARAMS = VehicleParams()
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"
CONFIGS = {name: yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())
           for name in ("paper", "fast")}
PAPER_DISTURBANCE = [0.1, 0.1, 0.1, 0.1]
CIRCLE_START = np.array([0.0, 1.0, -4.0] + [0.0] * 9)      # hovering on the circle at t = 0


def simulate(name, reference, duration, x0=None, disturbance=PAPER_DISTURBANCE,
             estimator=None, full_state=False):
    """Run the closed loop; returns times, true states, inputs and the MPC results."""
    cfg = CONFIGS[name]
    mpc = MpcConfig.from_mapping(cfg["mpc"])
    # Outcomes, not speed, are tested: solves bounded by max_iter only (no wall-clock limit),
    # so a loaded machine cannot turn them into fallbacks (bench/bench_controller.py measures
    # the speed). A limit of 0.9 Ts still did under two CPU hogs (fast preset).
    est_cfg = EstimatorConfig.from_mapping({**cfg["estimator"], **(estimator or {})})
    model = hover_model(PARAMS, mpc.Ts)
    ctrl = MpcController(model, mpc, PARAMS)
    ctrl.set_deterministic()
    est = PassThroughEstimator(model) if full_state else KalmanEstimator(model, est_cfg)
    dist = [make_input_disturbance({"kind": "constant", "value": disturbance})] \
        if disturbance is not None else []
    plant = Plant(PARAMS, dt_internal=min(2e-3, mpc.Ts / 10), input_disturbances=dist)
    sensor = Sensor(indices=tuple(range(12)) if full_state else (0, 1, 2, 6, 7, 8))
    x = np.zeros(12) if x0 is None else np.array(x0, dtype=float)
    est.reset(x)
    u_prev = model.u_op.copy()
    steps = int(round(duration / mpc.Ts))
    ts, xs, us, results = [], [], [], []
    for k in range(steps):
        t = k * mpc.Ts
        y = sensor.measure(x, t)
        x_hat = est.update(u_prev, y)
        res = ctrl.update(t, x_hat, reference, est.d_hat, est.disturbance_model)
        u_prev = res.u
        ts.append(t)
        xs.append(x)
        us.append(res.u)
        results.append(res)
        x = plant.step(x, res.u, mpc.Ts)
    return np.array(ts), np.array(xs), np.array(us), results


def normalized_rmse(metrics):
    """RMSE / range of the reference per axis, or / RMS of the reference if it is constant."""
    return {axis: m["nrmse_range_pct"] if m["nrmse_range_pct"] is not None
            else m["nrmse_rms_pct"] for axis, m in metrics.items() if axis != "xyz"}


@pytest.mark.parametrize("name,duration,max_overshoot", [("paper", 30.0, 0.05),
                                                         ("fast", 12.0, 0.10)])
def test_step_settles_with_bounded_overshoot(name, duration, max_overshoot):
    target = np.array([3.0, 2.0, -5.0])
    t, x, u, results = simulate(name, Setpoint(position=tuple(target)), duration)
    overshoot = np.max(x[:, :3] / target, axis=0) - 1.0
    assert np.all(overshoot < max_overshoot), overshoot
    assert np.abs(x[-1, :3] - target).max() < 0.01
    assert np.abs(x[:, [PHI, THETA]]).max() < 0.5
    lower, upper = PARAMS.input_bounds()
    assert np.all(u >= lower) and np.all(u <= upper)
    assert all(r.status in (MpcStatus.OK, MpcStatus.INACCURATE) for r in results)


@pytest.mark.parametrize("kind", ["input", "acceleration", "input_lateral"])
def test_offset_free_under_the_papers_input_disturbance(kind):
    target = np.array([3.0, 2.0, -5.0])
    x0 = np.concatenate([target, np.zeros(9)])
    t, x, _, _ = simulate("paper", Setpoint(position=tuple(target)), 40.0, x0=x0,
                          estimator={"disturbance_model": kind})
    last = t > t[-1] - 5.0
    assert np.abs(x[last, :3] - target).max() < 1e-3


def test_without_disturbance_states_there_is_an_offset():
    target = np.array([3.0, 2.0, -5.0])
    x0 = np.concatenate([target, np.zeros(9)])
    t, x, _, _ = simulate("paper", Setpoint(position=tuple(target)), 40.0, x0=x0,
                          estimator={"disturbance_model": "none"})
    assert np.abs(x[-1, :3] - target).max() > 0.1             # measured: metres


def test_paper_config_tracks_the_papers_circle():
    circle = Circle()                                          # x = sin(0.1 t), y = cos(0.1 t)
    t, x, _, results = simulate("paper", circle, 2 * np.pi / 0.1, x0=CIRCLE_START)
    nrmse = normalized_rmse(tracking_metrics(t, x[:, :3], circle.sample_many(t).position))
    assert all(v < 5.0 for v in nrmse.values()), nrmse
    assert all(r.status == MpcStatus.OK for r in results)


def test_fast_config_tracks_the_circle_better_on_every_axis():
    circle = Circle()
    duration = 2 * np.pi / 0.1
    rmse = {}
    for name in ("paper", "fast"):
        t, x, _, _ = simulate(name, circle, duration, x0=CIRCLE_START)
        m = tracking_metrics(t, x[:, :3], circle.sample_many(t).position)
        rmse[name] = np.array([m[a]["rmse"] for a in ("x", "y", "z")])
    assert np.all(rmse["fast"] < rmse["paper"]), rmse


def test_pass_through_estimator_closes_the_loop_too():
    circle = Circle()
    t, x, _, _ = simulate("fast", circle, 20.0, x0=CIRCLE_START, disturbance=None,
                          full_state=True)
    # After the start-up transient (the reference starts at 0.1 m/s, the vehicle at rest).
    m = tracking_metrics(t, x[:, :3], circle.sample_many(t).position, t_start=5.0)
    assert max(m[a]["rmse"] for a in ("x", "y", "z")) < 1e-3
