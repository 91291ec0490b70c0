"""NMPC (CasADi + IPOPT): converges, agrees with the LTV MPC near hover, falls back."""

import sys

import numpy as np
import pytest

from quad_mpc.estimator import EstimatorConfig
from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcStatus
from quad_mpc.mpc.ltv import LtvController
from quad_mpc.mpc.nmpc import NmpcController
from quad_mpc.pipeline import ControlPipeline
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

from .test_ltv import Setpoint

P = VehicleParams()
X0 = np.array([0.0, 0.0, -4.0] + [0.0] * 9)


@pytest.fixture(scope="module")
def nmpc():
    return NmpcController(hover_model(P, 0.02), MpcConfig(model="nmpc", N=10, M=10), P)


def test_nmpc_converges_and_matches_ltv_near_hover(nmpc):
    ref = Setpoint([0.1, -0.1, -4.05])
    ltv = LtvController(hover_model(P, 0.02), MpcConfig(model="ltv", N=10, M=10,
                                                        eps_abs=1e-8, eps_rel=1e-8), P)
    ltv.set_deterministic(True)
    a, b = ltv.update(0.0, X0, ref), nmpc.update(0.0, X0, ref)
    assert b.status == MpcStatus.OK and b.solver_status == "ipopt: Solve_Succeeded"
    np.testing.assert_allclose(b.u, a.u, rtol=0.02, atol=2e-3)


def test_nlp_that_does_not_converge_falls_back():
    bad = NmpcController(hover_model(P, 0.02), MpcConfig(model="nmpc", N=5, M=5, max_iter=1),
                         P)
    res = bad.update(0.0, X0, Setpoint([2.0, 0.0, -4.0]))
    assert res.fallback and res.status == MpcStatus.FALLBACK_LQR
    assert res.solver_status == "ipopt: Maximum_Iterations_Exceeded"
    assert np.all(np.isfinite(res.u))


def test_failed_nlp_walks_the_fallback_ladder_and_says_so():
    # An estimate of 1e200 N makes the NLP's numbers infinite: IPOPT stops, the shifted plan
    # is applied for fallback_steps steps, then the LQR; the status names IPOPT's verdict.
    c = NmpcController(hover_model(P, 0.02), MpcConfig(model="nmpc", N=10, M=10,
                                                       fallback_steps=2), P)
    ref = Setpoint([0.5, 0.0, -4.0])
    first = c.update(0.0, X0, ref, np.zeros(4), "input")
    assert first.status == MpcStatus.OK and not first.fallback
    seen = [c.update(0.02 * (k + 1), X0, ref, np.array([1e200, 0, 0, 0]), "input")
            for k in range(3)]
    assert [r.status for r in seen] == [MpcStatus.SHIFTED_PLAN, MpcStatus.SHIFTED_PLAN,
                                        MpcStatus.FALLBACK_LQR]
    assert all(r.fallback and r.solver_status.startswith("ipopt: ") and
               r.solver_status not in ("ipopt: Solve_Succeeded",) for r in seen)
    assert all(np.all(np.isfinite(r.u)) for r in seen)
    # The shifted plan's first move is the converged plan's second one.
    np.testing.assert_allclose(seen[0].u, first.predicted_inputs[1])
    # And once the estimate is sane again the NLP takes over (after the LQR's saturated
    # moves, whose rate penalty makes the next NLP a hard one, within a few steps).
    back = [c.update(0.1 + 0.02 * k, X0, ref, np.zeros(4), "input") for k in range(3)]
    assert back[-1].status == MpcStatus.OK and not back[-1].fallback


def test_missing_ipopt_plugin_is_one_config_error(monkeypatch):
    import casadi

    monkeypatch.setattr(casadi, "has_nlpsol", lambda name: False)
    with pytest.raises(ConfigError, match="IPOPT plugin"):
        ControlPipeline(P, MpcConfig(model="nmpc"), EstimatorConfig())


@pytest.mark.parametrize("model", ["ltv", "nmpc"])
def test_missing_casadi_is_one_config_error_hover_still_works(monkeypatch, model):
    # A shadowing None in sys.modules makes ``import casadi`` fail, as a missing package.
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ConfigError, match="need CasADi.*allowed without it: 'hover'"):
        ControlPipeline(P, MpcConfig(model=model), EstimatorConfig())
    ControlPipeline(P, MpcConfig(model="hover"), EstimatorConfig())
