"""Heading frame (quad_mpc.heading): the hover model re-used at any yaw, in the estimator and the
MPC. The exactness claim, the frame's algebra, the filter's equivalence with one linearized at
the heading, closed loops at any yaw (and their failure without the frame), and validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.estimator import EstimatorConfig, KalmanEstimator
from quad_mpc.heading import HeadingFrame, HeadingReference, check_measured
from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcController
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.scenario import Scenario
from quad_mpc.trajectories import Circle, Setpoint
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.state import PSI

PARAMS = VehicleParams()
MEASURED = (0, 1, 2, 6, 7, 8)


def turn(psi: float) -> np.ndarray:
    """T(psi): the 12x12 rotation of (x, y) and (vx, vy)."""
    c, s = math.cos(psi), math.sin(psi)
    t = np.eye(12)
    t[0:2, 0:2] = t[3:5, 3:5] = [[c, -s], [s, c]]
    return t


@pytest.mark.parametrize("psi", [0.3, 1.0, math.pi / 2, 2.5, -2.0])
def test_the_hover_model_at_any_yaw_is_the_turned_yaw_0_model(psi):
    m0, m = hover_model(PARAMS, 0.02), hover_model(PARAMS, 0.02, yaw=psi)
    t = turn(psi)
    np.testing.assert_allclose(m.A, t @ m0.A @ t.T, atol=1e-15)
    np.testing.assert_allclose(m.Ad, t @ m0.Ad @ t.T, atol=1e-14)
    np.testing.assert_allclose(m.Bd, t @ m0.Bd, atol=1e-15)


def test_frame_round_trips_and_identity():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(5, 12))
    f = HeadingFrame(1.234)
    np.testing.assert_allclose(f.states_out(f.states_in(x)), x, atol=1e-14)
    np.testing.assert_allclose(f.states_in(x[0])[[0, 1]], turn(1.234)[0:2, 0:2].T @ x[0, 0:2])
    assert f.states_in(x[0])[PSI] == pytest.approx(x[0, PSI] - 1.234)
    v = rng.normal(size=(4, 3))
    np.testing.assert_allclose(f.vectors_out(f.vectors_in(v)), v, atol=1e-14)
    d = rng.normal(size=6)
    np.testing.assert_allclose(f.disturbance_out(f.disturbance_in(d, "acceleration"),
                                                 "acceleration"), d, atol=1e-14)
    np.testing.assert_array_equal(f.disturbance_in(d[:4], "input"), d[:4])   # body inputs
    y = x[0][list(MEASURED)]
    np.testing.assert_allclose(f.measurement_in(y, MEASURED), f.states_in(x[0])[list(MEASURED)])
    ident = HeadingFrame()
    assert ident.identity and np.array_equal(ident.states_in(x), x)


def test_frame_follows_the_yaw_with_hysteresis():
    f = HeadingFrame()
    assert f.followed(0.09, 0.1) is f                 # within the threshold: unchanged
    g = f.followed(0.11, 0.1)
    assert g is not f and g.angle == pytest.approx(0.11)
    assert g.followed(0.11 + 2 * math.pi, 0.1) is g   # the same heading, wrapped
    assert f.followed(3.0, 0.0) is f                  # threshold 0: off


def test_filter_in_the_frame_equals_the_filter_linearized_at_that_yaw():
    """At a constant heading psi, the yaw-0 filter run in the frame and a filter built on the
    model linearized at psi give the same estimates (same Q, R: x and y alike)."""
    psi = 2.1
    scheduled = KalmanEstimator(hover_model(PARAMS, 0.02, measured=MEASURED),
                                EstimatorConfig(yaw_frame_threshold=0.1))
    direct = KalmanEstimator(hover_model(PARAMS, 0.02, yaw=psi, measured=MEASURED),
                             EstimatorConfig(yaw_frame_threshold=0.0))
    rng = np.random.default_rng(3)
    x0 = np.zeros(12)
    x0[[0, 1, 2, PSI]] = (1.0, -2.0, -3.0, psi)
    scheduled.reset(x0)
    direct.reset(x0)
    hover = np.array([PARAMS.hover_thrust, 0.0, 0.0, 0.0])
    for _ in range(200):
        u = hover + rng.normal(size=4) * [0.2, 0.01, 0.01, 0.0]
        y = x0[list(MEASURED)] + rng.normal(size=6) * 1e-3
        np.testing.assert_allclose(scheduled.update(u, y), direct.update(u, y), atol=1e-9)
    np.testing.assert_allclose(scheduled.d_hat, direct.d_hat, atol=1e-9)


def hold_at_yaw(preset: MpcConfig, yaw0: float, ref_yaw: float, threshold: float,
                seconds: float = 20.0) -> tuple[float, float]:
    """Closed loop on the nonlinear plant: start at rest at yaw0, hold (3, 2, -5) at ref_yaw.
    Returns (final position error [m], final yaw error [rad]); inf if the vehicle was lost."""
    mpc = MpcConfig.from_mapping({**preset.to_dict(), "yaw_frame_threshold": threshold})
    pipe = ControlPipeline(PARAMS, mpc, EstimatorConfig(yaw_frame_threshold=threshold),
                           MEASURED, "kalman", deterministic=True)
    plant = Plant(PARAMS, dt_internal=1e-3)
    ref = Setpoint(position=(3.0, 2.0, -5.0), yaw=ref_yaw)
    x = np.zeros(12)
    x[PSI] = yaw0
    try:
        for k in range(int(seconds / mpc.Ts)):
            out = pipe.step(k * mpc.Ts, x[list(MEASURED)], ref)
            x = plant.step(x, out.result.u, mpc.Ts)
    except ModelValidityError:
        return math.inf, math.inf
    return (float(np.linalg.norm(x[0:3] - (3.0, 2.0, -5.0))),
            abs(math.remainder(x[PSI] - ref_yaw, 2 * math.pi)))


FAST = MpcConfig()
PAPER = MpcConfig.from_mapping({"Ts": 0.25, "N": 30, "M": 2, "terminal_cost": False,
                                "max_reference_distance": 0.0, "time_limit": 0.2})


@pytest.mark.parametrize("preset", [FAST, PAPER], ids=["fast", "paper-like"])
@pytest.mark.parametrize("yaw", [1.0, math.pi / 2, math.pi, -2.5])
def test_holds_a_setpoint_at_any_yaw(preset, yaw):
    err, yaw_err = hold_at_yaw(preset, yaw, yaw, threshold=0.1)
    assert err < 0.01 and yaw_err < 0.01, (err, yaw_err)


def test_without_the_frame_the_yaw_0_model_loses_the_vehicle_at_a_right_angle():
    """What the frame fixes (the paper's single linearization): at yaw pi/2 the model swaps
    the roll and pitch effects on x and y."""
    err, _ = hold_at_yaw(FAST, math.pi / 2, math.pi / 2, threshold=0.0)
    assert err > 1.0


@pytest.mark.parametrize("preset", [FAST, PAPER], ids=["fast", "paper-like"])
@pytest.mark.parametrize("ref_yaw", [2.0, 3.0, -3.1])
def test_turns_to_a_new_heading_while_flying_a_step(preset, ref_yaw):
    err, yaw_err = hold_at_yaw(preset, 0.0, ref_yaw, threshold=0.1)
    assert err < 0.01 and yaw_err < 0.01, (err, yaw_err)


def test_without_the_yaw_governor_a_3_rad_turn_at_full_rate_loses_the_vehicle():
    """The prediction holds the heading over the horizon: wrong for a fast 3 rad turn."""
    no_governor = MpcConfig.from_mapping({**FAST.to_dict(), "max_yaw_error": 0.0})
    err, _ = hold_at_yaw(no_governor, 0.0, 3.0, threshold=0.1)
    assert err > 1.0


def test_near_yaw_0_the_frame_changes_nothing():
    """The paper's trajectories keep the yaw near 0: with the frame on, every number of the
    reproduction is bit-identical to the single linearization."""
    def run(threshold):
        mpc = MpcConfig.from_mapping({**FAST.to_dict(), "yaw_frame_threshold": threshold})
        pipe = ControlPipeline(PARAMS, mpc, EstimatorConfig(yaw_frame_threshold=threshold),
                               MEASURED, "kalman", deterministic=True)
        plant = Plant(PARAMS, dt_internal=1e-3, input_disturbances=[
            {"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}])
        x, out = np.zeros(12), []
        x[1], x[2] = 1.0, -4.0
        for k in range(300):
            res = pipe.step(k * mpc.Ts, x[list(MEASURED)], Circle())
            x = plant.step(x, res.result.u, mpc.Ts)
            out.append(res.result.u)
        return np.array(out), x

    (u_on, x_on), (u_off, _) = run(0.1), run(0.0)
    assert abs(x_on[PSI]) < 0.1          # never left the frame
    np.testing.assert_array_equal(u_on, u_off)


def test_predicted_states_come_back_in_world_coordinates():
    ctrl = MpcController(hover_model(PARAMS, 0.02), MpcConfig(), PARAMS)
    ctrl.set_deterministic(True)
    x = np.zeros(12)
    x[[0, 1, 2, PSI]] = (1.0, 2.0, -3.0, 2.0)
    res = ctrl.update(0.0, x, Setpoint(position=(1.0, 2.0, -3.0), yaw=2.0))
    states = np.asarray(res.predicted_states)
    np.testing.assert_array_equal(states[0], x)
    # holding the point: the plan stays there, at the world yaw
    np.testing.assert_allclose(states[:, [0, 1, 2]], np.tile([1.0, 2.0, -3.0], (31, 1)),
                               atol=1e-3)
    np.testing.assert_allclose(states[:, PSI], 2.0, atol=1e-3)


def test_reference_wrapper_turns_samples_and_refuses_garbage():
    f = HeadingFrame(math.pi / 2)
    s = HeadingReference(Setpoint(position=(1.0, 0.0, -2.0), yaw=math.pi / 2), f).sample_many(
        np.array([0.0, 1.0]))
    np.testing.assert_allclose(s.position, [[0.0, -1.0, -2.0]] * 2, atol=1e-15)
    np.testing.assert_allclose(s.yaw, [0.0, 0.0], atol=1e-15)

    class Garbage:
        def sample_many(self, times):
            return type("S", (), {"position": "abc", "velocity": None, "acceleration": None,
                                  "yaw": None})()

    with pytest.raises(ConfigError, match="reference samples"):
        HeadingReference(Garbage(), f).sample_many(np.array([0.0]))


@pytest.mark.parametrize("value", [-0.1, 4.0, "a", None, math.nan])
def test_threshold_and_governor_validation(value):
    with pytest.raises(ConfigError, match="yaw_frame_threshold"):
        MpcConfig(yaw_frame_threshold=value)
    with pytest.raises(ConfigError, match="yaw_frame_threshold"):
        EstimatorConfig(yaw_frame_threshold=value)
    with pytest.raises(ConfigError, match="max_yaw_error"):
        MpcConfig(max_yaw_error=value)


def test_world_axis_limits_and_partial_measurements_need_the_frame_off():
    with pytest.raises(ConfigError, match="per world axis"):
        MpcConfig(soft_limits={"x": [-10.0, 10.0]})
    MpcConfig(soft_limits={"x": [-10.0, 10.0]}, yaw_frame_threshold=0.0)      # allowed
    assert check_measured((0, 2, 8)) is not None and check_measured(MEASURED) is None
    model = hover_model(PARAMS, 0.02, measured=(0, 1, 2, 3, 6, 7, 8))     # vx, not vy
    with pytest.raises(ConfigError, match="both or neither"):
        KalmanEstimator(model, EstimatorConfig(measurement_noise=1e-4))
    KalmanEstimator(model, EstimatorConfig(measurement_noise=1e-4, yaw_frame_threshold=0.0))


SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"


def test_the_yawed_step_scenario_flies_in_process():
    """config/scenarios/yawed_step.yaml: the step to (3, 2, -5) while turning to pi/2, with the
    paper's input disturbance, through the same scenario path as `reproduce`."""
    run = closed_loop.run(Scenario.load(str(SCENARIOS / "yawed_step.yaml")))
    final = run.states[-1]
    assert np.linalg.norm(final[0:3] - (3.0, 2.0, -5.0)) < 0.01
    assert abs(final[PSI] - math.pi / 2) < 0.01
    assert np.abs(run.states[:, 6:8]).max() < 0.35        # no motor-saturation sag
    assert run.states[:, 2].max() < 0.05                 # never below the start (z down)
