"""NMPC (CasADi + IPOPT): converges, agrees with the LTV MPC near hover, falls back."""

import numpy as np
import pytest

from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcStatus
from quad_mpc.mpc.ltv import LtvController
from quad_mpc.mpc.nmpc import NmpcController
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
