"""The QP: equivalence with closed-form LQ solutions, input, motor and soft limits."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from quad_mpc.linearization import disturbance_matrices, hover_model, mixer_inverse_matrix
from quad_mpc.mpc import MpcStatus
from quad_sim.state import PHI, THETA

from .support import (EXACT, FAST, LOWER, PAPER, PARAMS, UPPER, Hold, closed_loop,
                      controller)

def closed_form(cfg, x0, u_prev, r, w=np.zeros(12), terminal_p=None):
    """Batch least-squares solution of the same finite-horizon LQ problem (no constraints).

    Returns the predicted absolute inputs u_0..u_{N-1}, shape (N, 4).
    """
    model = hover_model(PARAMS, cfg.Ts)
    ad, bd, c = model.Ad, model.Bd, model.C_track
    n, m, N, M = 12, 4, cfg.N, cfg.M
    wy, wu, wdu, wv = (np.array(cfg.output_weights), np.array(cfg.input_weights),
                       np.array(cfg.input_rate_weights), np.array(cfg.velocity_weights))
    dx0 = x0 - model.x_op
    dr = r - model.C_track @ model.x_op
    # Steady state for the reference and the disturbance (input weight/terminal centre).
    kkt = np.block([[ad - np.eye(n), bd], [c, np.zeros((4, m))]])
    xs_us = np.linalg.solve(kkt, np.concatenate([-w, dr]))
    x_s, u_s = xs_us[:n], xs_us[n:]
    # Prediction X = F dx0 + G S V + H, S the move-blocking map.
    s = np.zeros((N * m, M * m))
    for i in range(N):
        j = min(i, M - 1)
        s[i * m:(i + 1) * m, j * m:(j + 1) * m] = np.eye(m)
    f = np.zeros((N * n, n))
    g = np.zeros((N * n, N * m))
    h = np.zeros(N * n)
    a_pow = np.eye(n)
    for i in range(N):
        a_pow = ad @ a_pow
        f[i * n:(i + 1) * n] = a_pow
        for j in range(i + 1):
            g[i * n:(i + 1) * n, j * m:(j + 1) * m] = np.linalg.matrix_power(ad, i - j) @ bd
        h[i * n:(i + 1) * n] = sum(np.linalg.matrix_power(ad, k) @ w for k in range(i + 1))
    free = f @ dx0 + h
    gs = g @ s
    rows, rhs = [], []
    cy = np.kron(np.eye(N), np.diag(wy) @ c)
    rows.append(cy @ gs)
    rhs.append(np.kron(np.ones(N), wy * dr) - cy @ free)
    cv = np.zeros((3, n))
    cv[:, 3:6] = np.diag(wv)                           # velocity error, reference velocity 0
    rows.append(np.kron(np.eye(N), cv) @ gs)
    rhs.append(-np.kron(np.eye(N), cv) @ free)
    rows.append(np.kron(np.eye(N), np.diag(wu)) @ s)
    rhs.append(np.kron(np.ones(N), wu * u_s))
    d = np.eye(M * m) - np.eye(M * m, k=-m)
    rows.append(np.kron(np.eye(M), np.diag(wdu)) @ d)
    r3 = np.zeros(M * m)
    r3[:m] = wdu * (u_prev - model.u_op)
    rhs.append(r3)
    if terminal_p is not None:
        # xi_N = [x_N; v_{M-1}] against [x_s; u_s] with weight T = P - Q_xi (PSD).
        t = terminal_p
        evals, evecs = np.linalg.eigh(0.5 * (t + t.T))
        root = (evecs * np.sqrt(np.clip(evals, 0.0, None))).T
        sel = np.zeros((n + m, M * m))
        sel[:n] = gs[(N - 1) * n:]
        sel[n:, (M - 1) * m:] = np.eye(m)
        xi_free = np.concatenate([free[(N - 1) * n:], np.zeros(m)])
        rows.append(root @ sel)
        rhs.append(root @ (np.concatenate([x_s, u_s]) - xi_free))
    v, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return (s @ v).reshape(N, m) + model.u_op


def augmented_riccati(cfg):
    model = hover_model(PARAMS, cfg.Ts)
    n, m = 12, 4
    a = np.block([[model.Ad, model.Bd], [np.zeros((m, n)), np.eye(m)]])
    b = np.vstack([model.Bd, np.eye(m)])
    q_x = model.C_track.T @ np.diag(np.square(cfg.output_weights)) @ model.C_track
    q_x[3:6, 3:6] += np.diag(np.square(cfg.velocity_weights))
    q = scipy.linalg.block_diag(q_x, np.diag(np.square(cfg.input_weights)))
    r = np.diag(np.square(cfg.input_rate_weights))
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    return p, q, k


X0 = np.array([0.3, -0.2, -0.1, 0.05, 0.02, -0.03, 0.01, -0.02, 0.05, 0.0, 0.01, 0.0])
U_PREV = np.array([6.5, 0.01, -0.02, 0.001])
R_TRACK = np.array([0.5, 0.1, 0.2, 0.1])          # x, y, z, yaw


@pytest.mark.parametrize("n,m,kind,wv", [(10, 10, "none", 0.0), (12, 4, "input", 0.0),
                                         (8, 1, "none", 0.0), (10, 10, "input", 0.7)])
def test_unconstrained_mpc_equals_closed_form(n, m, kind, wv):
    cfg = dataclasses.replace(PAPER, N=n, M=m, input_weights=(0.2, 0.5, 0.5, 1.0),
                              input_rate_weights=(0.3, 2.0, 2.0, 3.0),
                              velocity_weights=(wv, wv, 2 * wv), **EXACT)
    ctrl = controller(cfg)
    ctrl._u_prev = U_PREV.copy()        # the rate penalty's previous input
    d = np.array([0.05, 0.01, -0.01, 0.002]) if kind == "input" else np.zeros(0)
    w = disturbance_matrices(ctrl.model, kind)[0] @ d
    res = ctrl.update(0.0, X0, Hold(R_TRACK[:3], R_TRACK[3]), d, kind)
    assert res.status == MpcStatus.OK and not res.clipped
    expected = closed_form(cfg, X0, U_PREV, R_TRACK, w)
    np.testing.assert_allclose(res.predicted_inputs, expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.u, expected[0], rtol=0, atol=1e-6)
    # Move blocking: inputs after the M-th move are held.
    assert np.all(res.predicted_inputs[m:] == res.predicted_inputs[m - 1])
    # Predicted states follow the linear model from x_hat with those inputs.
    x = X0 - ctrl.model.x_op
    for i in range(n):
        x = ctrl.model.Ad @ x + ctrl.model.Bd @ (res.predicted_inputs[i] - ctrl.model.u_op) + w
        np.testing.assert_allclose(res.predicted_states[i + 1], x + ctrl.model.x_op, atol=1e-6)
    np.testing.assert_array_equal(res.predicted_states[0], X0)
    assert res.cost >= 0.0 and math.isfinite(res.cost)


def test_terminal_cost_makes_the_first_move_the_infinite_horizon_lqr():
    cfg = dataclasses.replace(PAPER, N=5, M=5, terminal_cost=True,
                              input_weights=(0.2, 0.5, 0.5, 1.0),
                              input_rate_weights=(0.3, 2.0, 2.0, 3.0),
                              velocity_weights=(0.5, 0.5, 1.0), **EXACT)
    p, q, k = augmented_riccati(cfg)
    ctrl = controller(cfg)
    ctrl._u_prev = U_PREV.copy()
    ref = Hold(ctrl.model.x_op[:3], 0.0)                  # regulation to the origin
    res = ctrl.update(0.0, X0, ref)
    assert res.status == MpcStatus.OK
    expected = closed_form(cfg, X0, U_PREV, np.zeros(4), terminal_p=p - q)
    np.testing.assert_allclose(res.predicted_inputs, expected, rtol=0, atol=1e-6)
    xi = np.concatenate([X0 - ctrl.model.x_op, U_PREV - ctrl.model.u_op])
    np.testing.assert_allclose(res.u, U_PREV - k @ xi, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ctrl.lqr_gain, k, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("cfg,target,steps", [
    (PAPER, (0.0, 0.0, -200.0), 40),                    # full thrust
    (PAPER, (30.0, -20.0, -40.0), 60),
    (FAST, (30.0, -20.0, -40.0), 500),                  # with the reference governor
    (dataclasses.replace(FAST, max_reference_distance=0.0), (0.0, 0.0, -200.0), 150),
])
def test_aggressive_step_keeps_inputs_inside_the_bounds(cfg, target, steps):
    ctrl = controller(cfg)
    log = closed_loop(ctrl, Hold(target), steps)
    u = np.array([res.u for _, res in log])
    plans = np.array([res.predicted_inputs for _, res in log])
    assert np.all(u >= LOWER) and np.all(u <= UPPER)
    # The QP itself respects the bounds (the final clip is only a last line of defence).
    tol = 1e-3 * (UPPER - LOWER)
    assert np.all(plans >= LOWER - tol) and np.all(plans <= UPPER + tol)
    assert not any(res.clipped for _, res in log)
    assert all(res.status in (MpcStatus.OK, MpcStatus.INACCURATE) for _, res in log)
    assert all(math.isfinite(res.cost) for _, res in log)
    if target[2] == -200.0:
        # The bound is really active, so the test means something.
        assert np.isclose(u[:, 0].max(), UPPER[0], atol=1e-2)
    assert np.abs(log[-1][0][[PHI, THETA]]).max() < 0.6       # still upright


def test_motor_constraints_bound_every_rotor():
    cfg = dataclasses.replace(PAPER, motor_constraints=True)
    ctrl = controller(cfg)
    log = closed_loop(ctrl, Hold((5.0, 0.0, -100.0)), 40)
    minv = mixer_inverse_matrix(PARAMS) / PARAMS.omega_max ** 2
    fractions = np.array([minv @ res.predicted_inputs[0] for _, res in log])
    assert fractions.max() > 0.99                          # some rotor at its maximum
    # Within OSQP's tolerance: eps_rel (1e-4) times the largest QP vector (~100 m).
    assert fractions.min() > -1e-2 and fractions.max() < 1.0 + 1e-2
    assert all(res.status == MpcStatus.OK for _, res in log)


def test_soft_angle_limits_are_respected_when_feasible():
    lim = 0.04
    cfg = dataclasses.replace(PAPER, soft_limits={"phi": [-lim, lim], "theta": [-lim, lim]},
                              soft_penalty=1e3)
    free = closed_loop(controller(PAPER), Hold((3.0, 2.0, -5.0)), 40)
    assert max(np.abs(x[[PHI, THETA]]).max() for x, _ in free) > 1.5 * lim   # limit active
    log = closed_loop(controller(cfg), Hold((3.0, 2.0, -5.0)), 40)
    tilt = max(np.abs(x[[PHI, THETA]]).max() for x, _ in log)
    assert tilt < lim * 1.05
    assert max(res.soft_violation for _, res in log) < 2e-3
    assert all(res.status == MpcStatus.OK for _, res in log)


def test_infeasible_soft_limits_degrade_gracefully():
    # Start 3 m below an altitude band that cannot be reached within a step: the slack
    # absorbs the violation, the QP stays solvable and the inputs stay bounded.
    cfg = dataclasses.replace(PAPER, soft_limits={"z": [-10.0, -8.0], "phi": [-0.01, 0.01]})
    ctrl = controller(cfg)
    log = closed_loop(ctrl, Hold((0.0, 0.0, -9.0)), 30, x0=np.zeros(12))
    first = log[0][1]
    assert first.status in (MpcStatus.OK, MpcStatus.INACCURATE)
    assert first.soft_violation > 1.0
    for _, res in log:
        assert np.all(np.isfinite(res.u)) and np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
        assert np.all(np.isfinite(res.predicted_states))
    assert log[-1][0][2] < -8.0 + 0.05                     # entered the band eventually
    assert log[-1][1].soft_violation < 1e-2
