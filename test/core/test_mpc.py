"""Linear MPC on OSQP: configuration, closed-form equivalence, constraints, fallbacks."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml

from quad_mpc.linearization import disturbance_matrices, hover_model, mixer_inverse_matrix
from quad_mpc.mpc import MpcConfig, MpcController, MpcResult, MpcStatus
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant
from quad_sim.state import PHI, PSI, THETA

PARAMS = VehicleParams()
LOWER, UPPER = PARAMS.input_bounds()
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"
PAPER = MpcConfig.from_mapping(yaml.safe_load((CONFIG_DIR / "paper.yaml").read_text())["mpc"])
FAST = MpcConfig.from_mapping(yaml.safe_load((CONFIG_DIR / "fast.yaml").read_text())["mpc"])
# Tight tolerances for the comparisons with closed-form solutions.
EXACT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, scaling=10,
             soft_limits={})


class Samples:
    def __init__(self, position, velocity, acceleration, yaw):
        self.position, self.velocity, self.acceleration, self.yaw = (
            position, velocity, acceleration, yaw)


class Hold:
    """Minimal reference: a constant position and yaw; records the requested times."""

    def __init__(self, position, yaw=0.0):
        self.p = np.asarray(position, dtype=float)
        self.yaw = float(yaw)
        self.times = []

    def sample_many(self, times):
        times = np.asarray(times, dtype=float)
        self.times.append(times)
        n = times.size
        return Samples(np.tile(self.p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)),
                       np.full(n, self.yaw))


class Jump(Hold):
    """Position p0 before t_jump and p1 after."""

    def __init__(self, p0, p1, t_jump):
        super().__init__(p0)
        self.p1 = np.asarray(p1, dtype=float)
        self.t_jump = t_jump

    def sample_many(self, times):
        s = super().sample_many(times)
        s.position[np.asarray(times) >= self.t_jump] = self.p1
        return s


def controller(cfg, ts=None, generous_time_limit=True):
    """An MPC for cfg. Tests are about outcomes, not speed: unless told otherwise the OSQP time
    limit is raised to 0.9 Ts, so a loaded test machine cannot turn a solve into a fallback."""
    if generous_time_limit:
        cfg = dataclasses.replace(cfg, time_limit=max(cfg.time_limit, 0.9 * cfg.Ts))
    model = hover_model(PARAMS, cfg.Ts if ts is None else ts)
    return MpcController(model, cfg, PARAMS)


# ---------------------------------------------------------------------------- config
def test_config_files_load_and_default_is_fast():
    assert FAST == MpcConfig()
    assert (PAPER.Ts, PAPER.N, PAPER.M) == (0.25, 30, 2)
    assert (FAST.Ts, FAST.N, FAST.M) == (0.02, 30, 30)
    assert MpcConfig.from_mapping(PAPER.to_dict()) == PAPER
    assert MpcConfig.from_mapping(None) == MpcConfig()


@pytest.mark.parametrize("changes,match", [
    ({"N": 0}, "N must be an integer >= 1"),
    ({"M": 0}, "M must be an integer >= 1"),
    ({"N": 5, "M": 6}, "M = 6 must be <= prediction horizon"),
    ({"N": 5.0}, "N must be an integer"),
    ({"Ts": 0.0}, "Ts must be finite and > 0"),
    ({"time_limit": 0.02}, "time_limit"),
    ({"output_weights": [1.0, -1.0, 1.0, 1.0]}, "output_weights"),
    ({"output_weights": [0.0, 0.0, 0.0, 0.0]}, "at least one"),
    ({"input_weights": [1.0, 1.0]}, "input_weights must have 4"),
    ({"velocity_weights": [1.0, 1.0]}, "velocity_weights must have 3"),
    ({"input_weights": [0.0] * 4, "input_rate_weights": [0.0, 1.0, 1.0, 1.0]}, "u1 needs"),
    ({"soft_limits": {"roll": [-1, 1]}}, "unknown state"),
    ({"soft_limits": {"phi": [1, -1]}}, "lower < upper"),
    ({"soft_limits": {"phi": [None, None]}}, "at least one"),
    ({"soft_penalty": 0.0}, "soft_penalty"),
    ({"terminal_cost": "yes"}, "true or false"),
    ({"fallback_steps": -1}, "fallback_steps"),
    ({"max_iter": 0}, "max_iter"),
])
def test_config_validation(changes, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(MpcConfig(), **changes)


def test_from_mapping_rejects_unknown_keys_listing_allowed():
    with pytest.raises(ConfigError, match="unknown mpc setting.*'horizon'.*allowed.*'N'"):
        MpcConfig.from_mapping({"horizon": 30})


def test_soft_limits_are_normalised():
    cfg = MpcConfig(soft_limits={"theta": [-0.2, 0.3], "z": [None, 0.0]})
    assert cfg.soft_limits == (("z", -math.inf, 0.0), ("theta", -0.2, 0.3))
    assert cfg.to_dict()["soft_limits"] == {"z": [None, 0.0], "theta": [-0.2, 0.3]}
    assert MpcConfig.from_mapping(cfg.to_dict()) == cfg


def test_controller_rejects_inconsistent_setup():
    with pytest.raises(ConfigError, match="differs"):
        controller(PAPER, ts=0.1)
    with pytest.raises(ConfigError, match="output_weights"):
        MpcController(hover_model(PARAMS, 0.25, tracked=(0, 1, 2)), PAPER, PARAMS)
    ctrl = controller(PAPER)
    ref = Hold((0, 0, -1))
    with pytest.raises(ConfigError, match="x_hat"):
        ctrl.update(0.0, np.full(12, np.nan), ref)
    with pytest.raises(ConfigError, match="x_hat"):
        ctrl.update(0.0, np.zeros(11), ref)
    with pytest.raises(ConfigError, match="shape"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(3), "input")
    with pytest.raises(ConfigError, match="needs a disturbance"):
        ctrl.update(0.0, np.zeros(12), ref, None, "input")
    with pytest.raises(ConfigError, match="not detectable"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(6), "output")
    with pytest.raises(ConfigError, match="allowed"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(4), "wind")
    with pytest.raises(ConfigError, match="takes no disturbance"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(4), "none")

    class Broken(Hold):
        def sample_many(self, times):
            s = super().sample_many(times)
            s.position = s.position[:-1]
            return s

    with pytest.raises(ConfigError, match="sample_many returned shapes"):
        ctrl.update(0.0, np.zeros(12), Broken((0, 0, 0)))


# ---------------------------------------------------------------------------- closed form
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


def test_reference_preview_times_and_use():
    cfg = dataclasses.replace(PAPER, N=10)
    ref = Hold((0, 0, 0))
    ctrl = controller(cfg)
    ctrl.update(2.0, np.zeros(12), ref)
    np.testing.assert_allclose(ref.times[-1], 2.0 + 0.25 * np.arange(1, 11))
    # A reference jump 1 s ahead (inside the horizon) already changes the first move.
    quiet = controller(cfg).update(0.0, np.zeros(12), Hold((0, 0, 0)))
    ahead = controller(cfg).update(0.0, np.zeros(12), Jump((0, 0, 0), (1, 0, 0), 1.0))
    assert abs(ahead.u[2] - quiet.u[2]) > 1e-4            # pitch moment already moves
    np.testing.assert_allclose(quiet.u, ctrl.model.u_op, atol=1e-4)


def test_yaw_error_is_wrapped_relative_to_the_current_yaw():
    ctrl = controller(PAPER)
    x = np.zeros(12)
    x[PSI] = -math.pi + 0.1
    # The reference is 0.2 rad away through +-pi: turn the short way (negative yaw moment).
    res = ctrl.update(0.0, x, Hold((0, 0, 0), yaw=math.pi - 0.1))
    assert res.u[3] < 0.0
    assert abs(res.predicted_states[-1, PSI] - (-math.pi - 0.1)) < 0.05


def test_no_reference_holds_the_latched_position():
    x = np.zeros(12)
    x[:3] = (1.0, 2.0, -3.0)
    x[PSI] = 0.2
    x[3] = 0.5                           # drifting north
    ctrl = controller(PAPER)
    res = ctrl.update(0.0, x, None)
    assert res.status == MpcStatus.NO_REFERENCE and not res.fallback
    # Identical to an explicit hold at the position and yaw of that moment ...
    same = controller(PAPER).update(0.0, x, Hold((1.0, 2.0, -3.0), 0.2))
    assert same.status == MpcStatus.OK
    np.testing.assert_allclose(res.u, same.u, atol=1e-9)
    # ... and the hold point stays latched while the reference is missing.
    x2 = x.copy()
    x2[0] = 1.5
    res2 = ctrl.update(0.25, x2, None)
    ref = Hold((1.0, 2.0, -3.0), 0.2)
    twin = controller(PAPER)
    twin.update(0.0, x, ref)
    np.testing.assert_allclose(res2.u, twin.update(0.25, x2, ref).u, atol=1e-9)
    assert ctrl.update(0.5, x2, Hold((1.5, 2.0, -3.0), 0.2)).status == MpcStatus.OK


def test_reference_governor_limits_the_previewed_distance():
    far = Hold((100.0, 0.0, 0.0))
    near = Hold((5.0, 0.0, 0.0))
    cfg = dataclasses.replace(FAST, max_reference_distance=5.0)
    a = controller(cfg).update(0.0, np.zeros(12), far)
    b = controller(cfg).update(0.0, np.zeros(12), near)
    np.testing.assert_allclose(a.u, b.u, atol=1e-9)
    off = controller(dataclasses.replace(cfg, max_reference_distance=0.0))
    assert abs(off.update(0.0, np.zeros(12), far).u[2] - a.u[2]) > 1e-3


def test_disturbance_is_compensated_in_steady_state():
    cfg = dataclasses.replace(PAPER, **EXACT)
    ctrl = controller(cfg)
    d = np.array([0.1, 0.1, 0.1, 0.1])
    x = np.zeros(12)
    x[:3] = (3.0, 2.0, -5.0)
    ref = Hold((3.0, 2.0, -5.0))
    for k in range(40):
        res = ctrl.update(0.25 * k, x, ref, d, "input")
    np.testing.assert_allclose(res.u, ctrl.model.u_op - d, atol=1e-6)


# ---------------------------------------------------------------------------- constraints
def closed_loop(ctrl, ref, steps, x0=None):
    """Pass-through closed loop on the nonlinear plant (no disturbance)."""
    plant = Plant(PARAMS, dt_internal=ctrl.config.Ts / 10)
    x = np.zeros(12) if x0 is None else np.array(x0, dtype=float)
    out = []
    for k in range(steps):
        res = ctrl.update(k * ctrl.config.Ts, x, ref)
        out.append((x, res))
        x = plant.step(x, res.u, ctrl.config.Ts)
    return out


def test_reset_controller_repeats_a_fresh_one_exactly():
    """reset() must forget everything a run leaves in the solver, OSQP's adapted rho included
    (without restoring it, the inputs of the second pass below differed by 0.047)."""
    def inputs(ctrl):
        ctrl.set_deterministic(True)
        out = []
        for k in range(40):   # a fixed sequence of tilted, offset states (no closed loop)
            x = np.zeros(12)
            x[0], x[2], x[PHI] = 30.0 - 0.5 * k, 5.0, 0.3 * math.sin(k)
            out.append(ctrl.update(k * ctrl.config.Ts, x, Hold((0.0, 0.0, -4.0))).u)
        return np.array(out)

    used = controller(FAST)
    first = inputs(used)
    used.reset()
    again = inputs(used)
    fresh = inputs(controller(FAST))
    assert np.array_equal(first, fresh)        # the sequence itself is deterministic
    assert np.array_equal(again, fresh)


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


# ---------------------------------------------------------------------------- fallbacks
def test_iteration_starved_solver_falls_back_to_lqr_without_a_plan():
    cfg = dataclasses.replace(FAST, max_iter=1)
    ctrl = controller(cfg)
    res = ctrl.update(0.0, np.zeros(12), Hold((3.0, 2.0, -5.0)))
    assert res.status == MpcStatus.FALLBACK_LQR and res.status != 0 and res.fallback
    assert "maximum iterations" in res.solver_status
    assert math.isnan(res.cost)
    assert np.all(np.isfinite(res.u)) and np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
    assert res.predicted_states.shape == (cfg.N + 1, 12)
    assert res.predicted_inputs.shape == (cfg.N, 4)
    # The LQR pushes towards the reference: more thrust to climb.
    assert res.u[0] > PARAMS.hover_thrust


def test_fallback_ladder_shifted_plan_then_lqr_then_recovery():
    cfg = dataclasses.replace(PAPER, fallback_steps=3)
    ctrl = controller(cfg)
    ref = Hold((3.0, 2.0, -5.0))
    x = np.zeros(12)
    good = ctrl.update(0.0, x, ref)
    assert good.status == MpcStatus.OK and not good.fallback
    ctrl.update_solver_settings(max_iter=1)
    statuses = []
    for k in range(1, 6):
        res = ctrl.update(0.25 * k, x, ref)
        statuses.append(res.status)
        assert res.fallback and res.status != 0
        assert np.all(np.isfinite(res.u)) and np.all(res.u >= LOWER) and np.all(res.u <= UPPER)
        if res.status == MpcStatus.SHIFTED_PLAN:
            np.testing.assert_allclose(res.u, np.clip(good.predicted_inputs[k], LOWER, UPPER))
    assert statuses == [MpcStatus.SHIFTED_PLAN] * 3 + [MpcStatus.FALLBACK_LQR] * 2
    ctrl.update_solver_settings(max_iter=4000)
    assert ctrl.update(1.5, x, ref).status == MpcStatus.OK


def test_time_limit_is_reported_and_falls_back():
    ctrl = controller(dataclasses.replace(FAST, time_limit=1e-7), generous_time_limit=False)
    res = ctrl.update(0.0, np.zeros(12), Hold((3.0, 2.0, -5.0)))
    assert res.status == MpcStatus.FALLBACK_LQR
    assert "time limit" in res.solver_status
    with pytest.raises(ConfigError):
        controller(FAST).update_solver_settings(time_limit=1.0)
    with pytest.raises(ConfigError):
        controller(FAST).update_solver_settings(no_such_setting=1)


def test_final_clip_is_reported():
    # The LQR fallback is not bounded by construction: a far reference makes it ask for more
    # thrust than the motors have, and the final clip says so.
    ctrl = controller(dataclasses.replace(PAPER, max_iter=1))
    res = ctrl.update(0.0, np.zeros(12), Hold((0.0, 0.0, -1000.0)))
    assert res.status == MpcStatus.FALLBACK_LQR
    assert res.clipped and res.clip_amount > 1.0
    assert res.u[0] == UPPER[0]
    assert np.all(res.predicted_inputs[1:] <= UPPER) and np.all(res.predicted_inputs >= LOWER)


def test_result_type():
    res = controller(PAPER).update(0.0, np.zeros(12), Hold((0, 0, -1)))
    assert isinstance(res, MpcResult) and isinstance(res.status, MpcStatus)
    assert res.u.shape == (4,) and res.iterations > 0 and res.solve_time > 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.status = MpcStatus.OK
    assert [s.name for s in MpcStatus] == ["OK", "INACCURATE", "NO_REFERENCE",
                                           "SHIFTED_PLAN", "FALLBACK_LQR"]
