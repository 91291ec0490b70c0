"""LTV MPC: the hover QP at hover, the model choice and its errors."""

from types import SimpleNamespace

import numpy as np
import pytest

from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcController, MpcStatus
from quad_mpc.mpc.ltv import LtvController
from quad_mpc.mpc.models import make_controller
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.estimator import EstimatorConfig
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

P = VehicleParams()
TIGHT = dict(eps_abs=1e-8, eps_rel=1e-8, max_iter=100000)


class Setpoint:
    def __init__(self, pos, yaw=0.0):
        self.pos, self.yaw = np.asarray(pos, float), yaw

    def sample_many(self, ts):
        n = len(ts)
        zero = np.zeros((n, 3))
        return SimpleNamespace(position=np.tile(self.pos, (n, 1)), velocity=zero,
                               acceleration=zero, yaw=np.full(n, self.yaw))


def test_at_hover_the_ltv_qp_is_the_hover_qp():
    model = hover_model(P, 0.02)
    hover = MpcController(model, MpcConfig(**TIGHT), P)
    ltv = LtvController(model, MpcConfig(model="ltv", **TIGHT), P)
    hover.set_deterministic(True)
    ltv.set_deterministic(True)
    x = np.zeros(12)
    x[2] = -4.0
    ref = Setpoint([0.4, -0.3, -4.2])
    a, b = hover.update(0.0, x, ref), ltv.update(0.0, x, ref)
    assert b.status == MpcStatus.OK
    np.testing.assert_allclose(b.u, a.u, atol=1e-5)
    assert b.cost == pytest.approx(a.cost, rel=1e-6)


def test_ltv_holds_the_setpoint_it_is_given():
    ltv = LtvController(hover_model(P, 0.02), MpcConfig(model="ltv"), P)
    ltv.set_deterministic(True)
    x = np.zeros(12)
    res = ltv.update(0.0, x, Setpoint([1.0, 0.0, 0.0]))
    # Towards +x (NED): pitch down first (u3 < 0), and the plan moves towards the setpoint.
    assert res.predicted_states[-1, 0] > 0.05 and res.u[2] < 0.0
    assert res.status == MpcStatus.OK


def test_unknown_model_is_one_config_error():
    with pytest.raises(ConfigError, match="mpc.model: must be .hover., .ltv. or .nmpc."):
        make_controller(hover_model(P, 0.02), MpcConfig(model="mpc9000"), P)
    with pytest.raises(ConfigError, match="mpc.model: must be .hover., .ltv. or .nmpc."):
        ControlPipeline(P, MpcConfig(model="Hover"), EstimatorConfig())


def test_ltv_needs_full_control_horizon():
    with pytest.raises(ConfigError, match="M == N"):
        LtvController(hover_model(P, 0.02), MpcConfig(model="ltv", M=5), P)


def test_pipeline_with_ltv_uses_the_ekf_and_steps():
    pipe = ControlPipeline(P, MpcConfig(model="ltv"), EstimatorConfig(), deterministic=True)
    assert type(pipe.estimator).__name__ == "ExtendedKalmanEstimator"
    y = np.array([0.0, 0.0, -4.0, 0.0, 0.0, 0.0])
    for k in range(3):
        out = pipe.step(0.02 * k, y, Setpoint([0.0, 0.0, -4.0]))
    np.testing.assert_allclose(out.result.u[0], P.hover_thrust, rtol=0.05)
    assert out.d_hat.shape == (6,)          # input_lateral: input bias + lateral pair


def test_expm_stack_matches_scipy():
    import scipy.linalg

    from quad_mpc.mpc.ltv import expm_stack

    rng = np.random.default_rng(3)
    for scale in (0.01, 0.3, 3.0, 40.0):
        m = rng.normal(size=(6, 17, 17)) * scale
        np.testing.assert_allclose(expm_stack(m), scipy.linalg.expm(m), rtol=1e-11,
                                   atol=1e-11 * np.abs(scipy.linalg.expm(m)).max())
    np.testing.assert_array_equal(expm_stack(np.zeros((2, 5, 5))), np.broadcast_to(np.eye(5),
                                                                                    (2, 5, 5)))


class Circle:
    """The reference of a radius-2 m circle at ``w`` rad/s (analytic samples)."""

    def __init__(self, w):
        from quad_mpc.trajectories import make_trajectory

        self.tr = make_trajectory({"type": "circle", "radius": 2.0, "omega": w,
                                   "altitude": 4.0})

    def sample_many(self, ts):
        return self.tr.sample_many(ts)


@pytest.mark.parametrize("w", [1.0, 2.0])
def test_flatness_targets_fly_the_circle_open_loop(w):
    # The full-state targets with their body rates and the inputs with their torques are one
    # trajectory of the plant: held over each interval, u_ref carries x_ref[i] to x_ref[i+1].
    from quad_mpc.mpc.tracking import TrackingTargets
    from quad_sim.plant import Plant

    cfg = MpcConfig(model="ltv", max_yaw_error=0.0)
    ref = Circle(w)
    s = ref.sample_many([1.0])
    x_hat = np.zeros(12)
    x_hat[:3] = s.position[0]
    x_ref, u_ref = TrackingTargets(cfg, P).preview(1.0, x_hat, ref, np.zeros(4), "input")
    plant = Plant(P, dt_internal=1e-3)
    worst = 0.0
    for i in range(10):
        nxt = plant.step(x_ref[i], u_ref[i + 1], cfg.Ts)
        worst = max(worst, np.abs(nxt - x_ref[i + 1]).max())
    assert worst < 2e-3 * w * w
    assert np.abs(x_ref[:, 9:12]).max() > 0.05 * w      # the attitude rotates: rates > 0


@pytest.mark.parametrize("motors", [True, False])
def test_daqp_and_osqp_backends_solve_the_same_ltv_qp(motors):
    # A tilted, moving state (with the motor rows: an active rotor limit; without: the input
    # box as DAQP's simple bounds): both backends' plans agree.
    x = np.array([0.0, 2.0, -4.0, 4.0, 0.0, 0.0, -0.6, -0.5, 0.1, 0.5, -0.5, 0.2])
    ref = Circle(2.0)
    out = {}
    for solver in ("osqp", "daqp"):
        c = LtvController(hover_model(P, 0.02), MpcConfig(
            model="ltv", solver=solver, motor_constraints=motors,
            soft_limits={"phi": [-1.2, 1.2], "theta": [-1.2, 1.2]}, **TIGHT), P)
        c.set_deterministic(True)
        out[solver] = c.update(0.0, x, ref)
        assert out[solver].status == MpcStatus.OK, (solver, out[solver].solver_status)
    np.testing.assert_allclose(out["daqp"].predicted_inputs, out["osqp"].predicted_inputs,
                               atol=2e-4 * P.hover_thrust)
    assert out["daqp"].cost == pytest.approx(out["osqp"].cost, rel=1e-5)
    if motors:
        rotors = out["daqp"].predicted_inputs @ (LtvController(hover_model(P, 0.02), MpcConfig(
            model="ltv"), P).motor_matrix).T
        assert rotors.min() >= -1e-9 and rotors.max() <= 1.0 + 1e-9
        assert rotors.min() < 1e-6 or rotors.max() > 1.0 - 1e-6      # a limit is active


def test_position_soft_limits_are_absolute():
    # A floor at z <= -3.9 m (NED: at least 3.9 m up) while the vehicle is at 4 m and the
    # setpoint 2 m lower: the plan stops at the floor (it would not if the limit were taken
    # relative to the current position, as it once was).
    for solver in ("osqp", "daqp"):
        c = LtvController(hover_model(P, 0.02), MpcConfig(
            model="ltv", solver=solver, yaw_frame_threshold=0.0,
            soft_limits={"z": [None, -3.9]}, soft_penalty=1e4), P)
        c.set_deterministic(True)
        x = np.zeros(12)
        x[2] = -4.0
        res = c.update(0.0, x, Setpoint([0.0, 0.0, -2.0]))
        z = res.predicted_states[:, 2]
        # Near the floor (soft: the terminal cost pulls a little past it), and not pushed up
        # to z <= -7.9 as a limit relative to the current position would.
        assert z.max() <= -3.9 + 0.03 and z.min() >= -4.0 - 1e-3, (solver, z)
