"""Steady-state Kalman estimator with disturbance states, and the pass-through estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from quad_mpc.estimator import (EstimatorConfig, KalmanEstimator, PassThroughEstimator,
                                disturbance_noise, undetectable_modes)
from quad_mpc.linearization import disturbance_matrices, hover_model
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import PSI

PARAMS = VehicleParams()
MODEL = hover_model(PARAMS, 0.25)
FAST = hover_model(PARAMS, 0.02)


# ---------------------------------------------------------------------------- config
def test_config_defaults_and_round_trip():
    cfg = EstimatorConfig()
    assert cfg.disturbance_model == "input_lateral"
    assert len(cfg.process_noise) == 12
    assert EstimatorConfig.from_mapping(cfg.to_dict()) == cfg
    assert EstimatorConfig.from_mapping(None) == cfg
    assert EstimatorConfig(process_noise=1e-3).process_noise == (1e-3,)


@pytest.mark.parametrize("changes,match", [
    ({"disturbance_model": "wind"}, "disturbance_model"),
    ({"process_noise": [1e-3] * 5}, "process_noise"),
    ({"process_noise": [0.0] * 12}, r"estimator\.process_noise\[0\]: must be greater than 0"),
    ({"measurement_noise": [-1.0]}, r"measurement_noise\[0\]: must be greater than 0"),
    ({"disturbance_noise": float("nan")}, r"disturbance_noise\[0\]: must be a finite number"),
    ({"measurement_noise": "abc"}, "measurement_noise"),
])
def test_config_rejects_bad_values(changes, match):
    with pytest.raises(ConfigError, match=match):
        EstimatorConfig(**changes)


def test_from_mapping_rejects_unknown_keys_listing_allowed():
    with pytest.raises(ConfigError, match="allowed.*disturbance_model"):
        EstimatorConfig.from_mapping({"gain": 1.0})
    with pytest.raises(ConfigError):
        EstimatorConfig.from_mapping([1, 2])


def test_noise_sizes_are_checked_against_the_model():
    with pytest.raises(ConfigError, match="measurement_noise"):
        KalmanEstimator(MODEL, EstimatorConfig(measurement_noise=[1e-4] * 4))
    with pytest.raises(ConfigError, match="disturbance_noise"):
        KalmanEstimator(MODEL, EstimatorConfig(disturbance_noise=[1e-4] * 3))


# ---------------------------------------------------------------------------- the gain
@pytest.mark.parametrize("kind", ["none", "input", "acceleration", "input_lateral"])
def test_gain_is_the_steady_state_of_the_riccati_recursion(kind):
    cfg = EstimatorConfig(disturbance_model=kind)
    est = KalmanEstimator(MODEL, cfg)
    a, _, c = est.augmented_model
    n = a.shape[0]
    nd = n - 12
    q = np.diag(np.concatenate([cfg.process_noise, disturbance_noise(cfg, nd)]))
    r = np.diag(cfg.measurement_noise)
    # The a-priori covariance solves the filter DARE ...
    p = est.covariance
    s = c @ p @ c.T + r
    residual = a @ (p - p @ c.T @ np.linalg.solve(s, c @ p)) @ a.T + q - p
    assert np.abs(residual).max() < 1e-9 * max(1.0, np.abs(p).max())
    # ... and the gain equals the limit of the time-varying Kalman filter.
    pk = q.copy()
    for _ in range(20000):
        sk = c @ pk @ c.T + r
        gain_k = pk @ c.T @ np.linalg.inv(sk)
        p_next = a @ (pk - gain_k @ c @ pk) @ a.T + q
        if np.abs(p_next - pk).max() < 1e-15:
            break
        pk = p_next
    np.testing.assert_allclose(est.gain, pk @ c.T @ np.linalg.inv(c @ pk @ c.T + r),
                               rtol=0, atol=1e-6)
    # The error dynamics are stable.
    assert np.abs(np.linalg.eigvals((np.eye(n) - est.gain @ c) @ a)).max() < 1.0


def test_output_disturbance_model_is_refused_as_undetectable():
    with pytest.raises(ConfigError, match="not detectable.*integrators"):
        KalmanEstimator(MODEL, EstimatorConfig(disturbance_model="output"))
    # The PBH test itself: integrators + output offsets are undetectable, a stable mode is not.
    ed, cd = disturbance_matrices(MODEL, "output")
    a = np.block([[MODEL.Ad, ed], [np.zeros((6, 12)), np.eye(6)]])
    c = np.hstack([MODEL.C_meas, cd])
    bad = undetectable_modes(a, c)
    assert len(bad) == 1 and bad[0][1].shape[1] == 4          # x, y, z and psi offsets
    assert undetectable_modes(np.array([[0.5]]), np.zeros((1, 1))) == []
    assert len(undetectable_modes(np.array([[1.0]]), np.zeros((1, 1)))) == 1


# ---------------------------------------------------------------------------- behaviour
def simulate_linear(est, model, kind, d_true, steps, seed=0):
    """Run the discrete augmented model with a known disturbance through the estimator."""
    ed, _ = disturbance_matrices(model, kind)
    rng = np.random.default_rng(seed)
    x = np.zeros(12)
    x[:3] = (1.0, -2.0, -3.0)
    est.reset(x)
    for _ in range(steps):
        du = rng.normal(size=4) * np.array([0.2, 0.01, 0.01, 0.001])
        x = model.Ad @ x + model.Bd @ du + ed @ d_true
        est.update(model.u_op + du, model.C_meas @ (model.x_op + x))
    return x


@pytest.mark.parametrize("kind,d_true", [
    ("input", np.array([0.1, 0.1, 0.1, 0.1])),
    ("acceleration", np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])),
    ("input_lateral", np.array([0.1, 0.1, 0.1, 0.1, 0.47, -0.3])),
])
def test_disturbance_and_state_are_recovered(kind, d_true):
    # The truth here is the linear model at yaw 0 (the yaw drifts far from 0): heading frame off.
    est = KalmanEstimator(MODEL, EstimatorConfig(disturbance_model=kind, yaw_frame_threshold=0))
    x = simulate_linear(est, MODEL, kind, d_true, 300)
    np.testing.assert_allclose(est.d_hat, d_true, atol=1e-6)
    np.testing.assert_allclose(est.x_hat, MODEL.x_op + x, atol=1e-6)
    assert est.disturbance_model == kind


def test_without_disturbance_states_the_estimate_is_biased():
    est = KalmanEstimator(MODEL, EstimatorConfig(disturbance_model="none"))
    x = simulate_linear(est, MODEL, "input", np.array([0.1, 0.1, 0.1, 0.1]), 300)
    assert np.abs(est.x_hat - (MODEL.x_op + x)).max() > 1e-3
    assert est.d_hat.shape == (0,)


def test_update_order_predict_then_correct():
    est = KalmanEstimator(FAST, EstimatorConfig(disturbance_model="none"))
    x0 = np.zeros(12)
    x0[3] = 1.0                                   # moving north at 1 m/s
    est.reset(x0)
    # A measurement exactly equal to the prediction leaves the prediction unchanged.
    x1 = FAST.Ad @ x0
    out = est.update(FAST.u_op, FAST.C_meas @ x1)
    np.testing.assert_allclose(out, x1, atol=1e-12)


def test_bad_measurements_are_rejected_without_corrupting_the_state():
    est = KalmanEstimator(MODEL, EstimatorConfig())
    est.reset(np.arange(12.0) * 0.01, d0=[0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    before_x, before_d = est.x_hat, est.d_hat
    for u, y in ((MODEL.u_op, [np.nan] * 6), (MODEL.u_op, [0.0] * 5),
                 ([np.inf, 0, 0, 0], [0.0] * 6), ([1.0, 2.0], [0.0] * 6)):
        with pytest.raises(ConfigError):
            est.update(u, y)
        np.testing.assert_array_equal(est.x_hat, before_x)
        np.testing.assert_array_equal(est.d_hat, before_d)
    with pytest.raises(ConfigError):
        est.reset(np.zeros(12), d0=[0.0] * 3)
    with pytest.raises(ConfigError):
        est.reset(np.zeros(11))


def test_yaw_innovation_is_wrapped():
    est = KalmanEstimator(MODEL, EstimatorConfig(disturbance_model="none"))
    x0 = np.zeros(12)
    x0[PSI] = math.pi - 0.01
    est.reset(x0)
    # The true yaw crossed +pi; the sensor reports it wrapped to about -pi.
    y = np.zeros(6)
    y[5] = -math.pi + 0.01
    x_hat = est.update(MODEL.u_op, y)
    # Innovation of +0.02 rad, not -6.26 rad: the estimate moves a little, towards +pi.
    assert x_hat[PSI] > math.pi - 0.01 and x_hat[PSI] < math.pi + 0.02


def test_pass_through():
    est = PassThroughEstimator(MODEL)
    assert est.disturbance_model == "none" and est.d_hat.shape == (0,)
    y = np.arange(12.0)
    out = est.update(MODEL.u_op, y)
    np.testing.assert_array_equal(out, y)
    out[0] = 99.0                                   # returned arrays are copies
    np.testing.assert_array_equal(est.x_hat, y)
    with pytest.raises(ConfigError):
        est.update(MODEL.u_op, np.arange(6.0))
    with pytest.raises(ConfigError):
        est.update([np.nan] * 4, y)
    est.reset(np.zeros(12))
    np.testing.assert_array_equal(est.x_hat, np.zeros(12))
    with pytest.raises(ConfigError):
        est.reset(np.zeros(12), d0=[1.0])


def test_covariance_is_symmetric_positive_definite():
    est = KalmanEstimator(FAST, EstimatorConfig(disturbance_model="acceleration"))
    p = est.covariance
    np.testing.assert_allclose(p, p.T, atol=1e-12 * np.abs(p).max())
    assert np.linalg.eigvalsh(0.5 * (p + p.T)).min() > 0.0
    with pytest.raises(ValueError):
        est.gain[0, 0] = 1.0
    assert scipy.linalg.norm(est.gain) > 0.0
