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
    assert out.d_hat.shape == (4,)
