"""Benchmark: one controller step (Kalman update + QP update + solve + extraction).

For each configuration the closed loop (nonlinear plant, paper's constant input disturbance)
runs a scenario, driven by the OSQP backend (``mpc.solver: osqp``); at every state the DAQP
backend (``mpc.solver: daqp``) and the same MPC formulated with CVXPY (parameters, OSQP
through CVXPY, same tolerances, warm start) solve the same step from the same applied input.
Each step's ``estimator.update`` + ``controller.update`` time is measured with
``time.perf_counter`` (wall) and ``time.thread_time`` (CPU; it excludes the time the thread
was preempted, so it shows how much of a wall-time tail is other load), and printed beside
the targets (p50 <= 0.10 ms, p99 <= 0.25 ms, >= 20x faster than CVXPY at p50), with the
largest difference of each first move from OSQP's.

With ``--tracking`` it instead prints the closed-loop figures quoted in docs/controller.md
(normalized RMSE on the paper's trajectories, step response, offset-free check, soft limits,
large steps); ``--design`` prints the measurements behind the tuning choices.

Run from the repository root::

    scripts/run.sh python bench/bench_controller.py          # timing, all cases
    scripts/run.sh python bench/bench_controller.py --quick --scenario circle
    scripts/run.sh python bench/bench_controller.py --tracking  # closed-loop quality figures
    scripts/run.sh python bench/bench_controller.py --design    # why the weights/settings
    scripts/run.sh python bench/bench_controller.py --parts     # CPU time of each part

CVXPY (requirements-bench.txt) is optional: without it that column is skipped with a note. To
measure it without touching the project's environment::

    .venv/bin/python -m pip install --target /tmp/cvx --no-deps cvxpy==1.9.3 clarabel scs qdldl
    PYTHONPATH=/tmp/cvx scripts/run.sh python bench/bench_controller.py --quick

Numbers depend on the machine and its load; docs/controller.md lists what was measured.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import importlib.util
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc.estimator import EstimatorConfig, KalmanEstimator  # noqa: E402
from quad_mpc.linearization import (disturbance_matrices, hover_model,  # noqa: E402
                                    mixer_inverse_matrix)
from quad_mpc.metrics import step_metrics, tracking_metrics  # noqa: E402
from quad_mpc.mpc import MpcConfig, MpcController, MpcStatus  # noqa: E402
from quad_mpc.trajectories import Circle, ComplexHelix, Helix, Setpoint  # noqa: E402
from quad_sim.errors import ModelValidityError  # noqa: E402
from quad_sim.params import VehicleParams  # noqa: E402
from quad_sim.plant import Plant  # noqa: E402
from quad_sim.sensor import Sensor  # noqa: E402
from quad_sim.state import NU, NX, PSI, STATE_NAMES  # noqa: E402

PARAMS = VehicleParams()


def _wrap(a):
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


class CvxpyMpc:
    """The same MPC as :class:`quad_mpc.mpc.MpcController`, written with CVXPY parameters.

    Same decision variables, cost (including the velocity term), constraints, targets, governor
    and re-centring; solved by
    OSQP through CVXPY with the same tolerances and warm start. No fallback ladder (a failed
    solve raises) -- it is a timing and correctness baseline only.
    """

    def __init__(self, model, cfg: MpcConfig, params: VehicleParams) -> None:
        import cvxpy as cp

        self.cp, self.model, self.cfg = cp, model, cfg
        n, m, N, M = NX, NU, cfg.N, cfg.M
        ad, bd, ct = model.Ad, model.Bd, model.C_track
        ny = ct.shape[0]
        self.block = np.minimum(np.arange(N), M - 1)
        wy, wu, wdu = (np.array(cfg.output_weights), np.array(cfg.input_weights),
                       np.array(cfg.input_rate_weights))
        lb, ub = params.input_bounds()
        self.lb, self.ub = lb, ub
        kkt = np.block([[ad - np.eye(n), bd], [ct, np.zeros((ny, m))]])
        tmap = np.linalg.pinv(kkt)
        self.t_w, self.t_r = -tmap[:, :n], tmap[:, n:]
        self.a_vv = model.A[3:6, 3:6]
        self.ff = np.linalg.pinv(np.column_stack([model.A[3:6, 6], model.A[3:6, 7],
                                                  model.B[3:6, 0]]))
        self.tracked = list(model.tracked)
        self.u_prev = np.array(model.u_op)
        self.failures = 0
        self.solver_time = 0.0

        sel = np.zeros((N, M))                         # blocked input of each step
        sel[np.arange(N), self.block] = 1.0
        self.x0 = cp.Parameter((1, n))
        self.w = cp.Parameter((1, n))
        self.r = cp.Parameter((N, ny))
        self.du_prev = cp.Parameter((1, m))
        X = cp.Variable((N, n))
        V = cp.Variable((M, m))
        self.X, self.V = X, V
        cons = [X[0:1] == self.x0 @ ad.T + V[0:1] @ bd.T + self.w]
        if N > 1:
            cons.append(X[1:] == X[:-1] @ ad.T + sel[1:] @ V @ bd.T
                        + np.ones((N - 1, 1)) @ self.w)
        cons += [V >= lb - model.u_op, V <= ub - model.u_op]
        if cfg.motor_constraints:
            minv = mixer_inverse_matrix(params) / params.omega_max ** 2
            base = minv @ model.u_op
            cons += [V @ minv.T >= -base, V @ minv.T <= 1.0 - base]
        cost = cp.sum_squares(cp.multiply(X @ ct.T - self.r, np.tile(wy, (N, 1))))
        wv = np.array(cfg.velocity_weights)
        if np.any(wv > 0):
            self.v_ref = cp.Parameter((N, 3))
            cost += cp.sum_squares(cp.multiply(X[:, 3:6] - self.v_ref, np.tile(wv, (N, 1))))
        else:
            self.v_ref = None
        if np.any(wu > 0):
            self.u_ref = cp.Parameter((N, m))
            cost += cp.sum_squares(cp.multiply(sel @ V - self.u_ref, np.tile(wu, (N, 1))))
        else:
            self.u_ref = None
        cost += cp.sum_squares(cp.multiply(V[0:1] - self.du_prev, wdu[None, :]))
        if M > 1:
            cost += cp.sum_squares(cp.multiply(V[1:] - V[:-1], np.tile(wdu, (M - 1, 1))))
        if cfg.terminal_cost:
            a = np.block([[ad, bd], [np.zeros((m, n)), np.eye(m)]])
            b = np.vstack([bd, np.eye(m)])
            q_x = ct.T @ np.diag(wy ** 2) @ ct
            q_x[3:6, 3:6] += np.diag(wv ** 2)
            q = scipy.linalg.block_diag(q_x, np.diag(wu ** 2))
            rr = np.diag(np.maximum(wdu ** 2, 1e-8))
            p = scipy.linalg.solve_discrete_are(a, b, q, rr)
            t = p - q
            evals, evecs = np.linalg.eigh(0.5 * (t + t.T))
            root = (evecs * np.sqrt(np.clip(evals, 0.0, None))).T
            self.xi_end = cp.Parameter(n + m)
            cost += cp.sum_squares(root[:, :n] @ X[N - 1] + root[:, n:] @ V[M - 1]
                                   - root @ self.xi_end)
        else:
            self.xi_end = None
        self.soft = []
        if cfg.soft_limits:
            S = cp.Variable((len(cfg.soft_limits), N))
            cons.append(S >= 0)
            for k, (name, lo, hi) in enumerate(cfg.soft_limits):
                j = STATE_NAMES.index(name)
                if j < 3:
                    raise NotImplementedError("baseline: position limits not implemented")
                if math.isfinite(lo):
                    cons.append(X[:, j] + S[k] >= lo - model.x_op[j])
                if math.isfinite(hi):
                    cons.append(X[:, j] - S[k] <= hi - model.x_op[j])
            cost += cfg.soft_penalty * cp.sum(S)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        self.solver_args = dict(solver=cp.OSQP, warm_start=True, eps_abs=cfg.eps_abs,
                                eps_rel=cfg.eps_rel, max_iter=cfg.max_iter, polish=cfg.polishing,
                                time_limit=10.0, check_termination=cfg.check_termination,
                                adaptive_rho=cfg.adaptive_rho, rho=cfg.rho, scaling=cfg.scaling,
                                verbose=False)

    def update(self, t, x_hat, reference, d_hat, kind):
        model, cfg, N = self.model, self.cfg, self.cfg.N
        n = NX
        w = disturbance_matrices(model, kind)[0] @ d_hat if d_hat.size else np.zeros(n)
        origin = np.array(model.x_op)
        origin[0:3] = x_hat[0:3]
        s = reference.sample_many(t + cfg.Ts * np.arange(1, N + 1))
        pos, vel, acc, yaw = (np.array(s.position), np.array(s.velocity),
                              np.array(s.acceleration), np.array(s.yaw))
        if cfg.max_reference_distance > 0:
            delta = pos - x_hat[0:3]
            dist = np.linalg.norm(delta, axis=1)
            far = dist > cfg.max_reference_distance
            pos[far] = x_hat[0:3] + delta[far] * (cfg.max_reference_distance / dist[far])[:, None]
        full = np.zeros((N, n))
        full[:, 0:3] = pos - origin[0:3]
        full[:, 3:6] = vel
        full[:, PSI] = _wrap(x_hat[PSI] - model.x_op[PSI]) + _wrap(yaw - x_hat[PSI])
        r = full[:, self.tracked]
        dx0 = x_hat - origin
        dx0[PSI] = _wrap(dx0[PSI])
        steady = self.t_r @ r[-1] + self.t_w @ w
        ff = (acc - vel @ self.a_vv.T) @ self.ff.T
        self.x0.value, self.w.value, self.r.value = dx0[None, :], w[None, :], r
        self.du_prev.value = (self.u_prev - model.u_op)[None, :]
        if self.v_ref is not None:
            self.v_ref.value = vel
        if self.u_ref is not None:
            u_ref = np.tile(steady[n:], (N, 1))
            u_ref[:, 0] += ff[:, 2]
            self.u_ref.value = u_ref
        if self.xi_end is not None:
            xi = np.array(steady)
            xi[3:6] += vel[-1]
            xi[6:8] += ff[-1, :2]
            xi[n] += ff[-1, 2]
            self.xi_end.value = xi
        self.problem.solve(**self.solver_args)
        self.solver_time = self.problem.solver_stats.solve_time or 0.0
        if self.problem.status not in ("optimal", "optimal_inaccurate"):
            self.failures += 1
            return self.u_prev
        u = np.clip(self.V.value[0] + model.u_op, self.lb, self.ub)
        self.u_prev = u
        return u


def load(name: str) -> tuple[MpcConfig, EstimatorConfig]:
    data = yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text())
    return MpcConfig.from_mapping(data["mpc"]), EstimatorConfig.from_mapping(data["estimator"])


def have_cvxpy() -> bool:
    if importlib.util.find_spec("cvxpy") is None:
        return False
    # CVXPY falls back to its SciPy canonicalization backend for this problem and says so once
    # per problem; that only affects the one-off canonicalization, not the per-step solve.
    warnings.filterwarnings("ignore", message=".*CPP backend.*", category=UserWarning)
    warnings.filterwarnings("ignore", message=".*Solution may be inaccurate.*",
                            category=UserWarning)
    return True


#: Targets of issue "Speed" for the controller step (printed beside each figure).
TARGET_P50_MS, TARGET_P99_MS, TARGET_VS_CVXPY = 0.10, 0.25, 20.0


def _mark(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _setup(mpc_cfg, est_cfg, scenario, duration):
    """Model, estimator, plant, sensor, reference (discretized, as the ROS graph sends it and
    the in-process loop uses it), initial state and step count of a timing case."""
    model = hover_model(PARAMS, mpc_cfg.Ts)
    est = KalmanEstimator(model, est_cfg)
    plant = Plant(PARAMS, dt_internal=min(1e-3, mpc_cfg.Ts / 10),
                  input_disturbances=[{"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}])
    span = duration + (mpc_cfg.N + 2) * mpc_cfg.Ts
    if scenario == "circle":
        ref = Circle().discretize(mpc_cfg.Ts, duration=span)
        x = np.array([0.0, 1.0, -4.0] + [0.0] * 9)
    else:
        ref = Setpoint(position=(3.0, 2.0, -5.0)).discretize(mpc_cfg.Ts, duration=span)
        x = np.zeros(12)
    est.reset(x)
    return model, est, plant, Sensor(), ref, x, int(round(duration / mpc_cfg.Ts))


def _controllers(model, mpc_cfg):
    ctrls = {name: MpcController(model, dataclasses.replace(mpc_cfg, solver=name), PARAMS)
             for name in ("osqp", "daqp")}
    for c in ctrls.values():
        c.set_deterministic(True)       # timing, not time limits, is what is measured
    return ctrls


def _timed_loop(name, mpc_cfg, est_cfg, scenario, duration):
    """One backend alone in its closed loop: per step wall and CPU time of
    estimator.update + update, the solver's own time, iterations and non-OK steps."""
    model, est, plant, sensor, ref, x, steps = _setup(mpc_cfg, est_cfg, scenario, duration)
    if name == "cvxpy":
        ctrl = CvxpyMpc(model, mpc_cfg, PARAMS)
    else:
        ctrl = _controllers(model, mpc_cfg)[name]
    u = model.u_op.copy()
    out = {"wall": [], "cpu": [], "solver": [], "iters": [], "not_ok": 0}
    for k in range(steps):
        t = k * mpc_cfg.Ts
        y = sensor.measure(x, t)
        c0, t0 = time.thread_time(), time.perf_counter()
        x_hat = est.update(u, y)
        res = ctrl.update(t, x_hat, ref, est.d_hat, est.disturbance_model)
        out["wall"].append(time.perf_counter() - t0)
        out["cpu"].append(time.thread_time() - c0)
        if name == "cvxpy":
            u = res
            out["solver"].append(ctrl.solver_time)
        else:
            u = res.u
            out["solver"].append(res.solve_time)
            out["iters"].append(res.iterations)
            out["not_ok"] += res.status not in (MpcStatus.OK, MpcStatus.INACCURATE)
        x = plant.step(x, u, mpc_cfg.Ts)
    if name == "cvxpy":
        out["not_ok"] = ctrl.failures
    return out


def _first_moves(mpc_cfg, est_cfg, scenario, duration, with_cvxpy):
    """Largest difference of each first move from OSQP's, at the states of a closed loop
    driven by OSQP (every backend continues from the input actually applied)."""
    model, est, plant, sensor, ref, x, steps = _setup(mpc_cfg, est_cfg, scenario, duration)
    ctrls = _controllers(model, mpc_cfg)
    base = CvxpyMpc(model, mpc_cfg, PARAMS) if with_cvxpy else None
    u = model.u_op.copy()
    du = {"daqp": 0.0, "cvxpy": 0.0}
    for k in range(steps):
        t = k * mpc_cfg.Ts
        x_hat = est.update(u, sensor.measure(x, t))
        moves = {}
        for name, ctrl in ctrls.items():
            ctrl._u_prev = np.array(u)
            moves[name] = ctrl.update(t, x_hat, ref, est.d_hat, est.disturbance_model).u
        if base is not None:
            base.u_prev = u
            moves["cvxpy"] = base.update(t, x_hat, ref, est.d_hat, est.disturbance_model)
        u = moves["osqp"]
        for name in moves:
            if name != "osqp" and k >= 2:
                du[name] = max(du[name], float(np.abs(moves[name] - u).max()))
        x = plant.step(x, u, mpc_cfg.Ts)
    return du


def run_case(label, mpc_cfg, est_cfg, scenario, duration, with_cvxpy):
    """Time each backend (and CVXPY) alone in its own closed loop, then compare first moves
    at the same states. Returns {backend: p50 [ms]}."""
    names = ["osqp", "daqp"] + (["cvxpy"] if with_cvxpy else [])
    timed = {name: _timed_loop(name, mpc_cfg, est_cfg, scenario, duration) for name in names}
    du = _first_moves(mpc_cfg, est_cfg, scenario, duration, with_cvxpy)
    skip = 2                              # first solves include one-off work (factorisation)
    p50 = {}
    steps = len(timed["osqp"]["wall"])
    print(f"{label} ({steps} steps; step = estimator.update + controller.update, wall; "
          "each backend alone in its own loop)")
    print(f"  {'backend':<7} {'p50 [ms]':>9} {'':7} {'p99 [ms]':>9} {'':7} {'max':>6}  "
          f"{'CPU p99':>7}  {'solver p50':>10}  {'iter p50/max':>12}  {'fallbacks':>9}  "
          f"{'max |du| vs OSQP':>16}")
    for name in names:
        r = timed[name]
        w = np.array(r["wall"][skip:]) * 1e3
        p50[name] = float(np.percentile(w, 50))
        p99 = float(np.percentile(w, 99))
        c99 = float(np.percentile(np.array(r["cpu"][skip:]) * 1e3, 99))
        it = (f"{np.percentile(r['iters'][skip:], 50):4.0f}/{max(r['iters'][skip:]):<5d}"
              if r["iters"] else "")
        dmax = f"{du[name]:16.1e}" if name in du else f"{'':16}"
        print(f"  {name:<7} {p50[name]:9.3f} {_mark(p50[name] <= TARGET_P50_MS):7} "
              f"{p99:9.3f} {_mark(p99 <= TARGET_P99_MS):7} {w.max():6.2f}  {c99:7.3f}  "
              f"{np.percentile(r['solver'][skip:], 50) * 1e3:10.3f}  {it:>12}  "
              f"{r['not_ok']:9d}  {dmax}")
    if with_cvxpy:
        for name in ("osqp", "daqp"):
            ratio = p50["cvxpy"] / p50[name]
            print(f"  {name} vs CVXPY at p50: {ratio:5.1f}x faster (target >= "
                  f"{TARGET_VS_CVXPY:.0f}x: {_mark(ratio >= TARGET_VS_CVXPY)})")
    print(f"  targets: p50 <= {TARGET_P50_MS} ms, p99 <= {TARGET_P99_MS} ms; DAQP's solver "
          "time includes its unconstrained check (0 iterations: DAQP not called)", flush=True)
    return p50


def closed_loop(mpc_cfg, est_cfg, ref, duration, x0, disturbance=True):
    """Plain closed loop (same order as the tests); returns t, x, statuses, iterations."""
    model = hover_model(PARAMS, mpc_cfg.Ts)
    est = KalmanEstimator(model, est_cfg)
    ctrl = MpcController(model, mpc_cfg, PARAMS)
    dist = [{"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}] if disturbance else []
    plant = Plant(PARAMS, dt_internal=min(1e-3, mpc_cfg.Ts / 10), input_disturbances=dist)
    sensor = Sensor()
    x = np.array(x0, dtype=float)
    est.reset(x)
    u = model.u_op.copy()
    ts, xs, st, it = [], [], [], []
    for k in range(int(round(duration / mpc_cfg.Ts))):
        t = k * mpc_cfg.Ts
        x_hat = est.update(u, sensor.measure(x, t))
        res = ctrl.update(t, x_hat, ref, est.d_hat, est.disturbance_model)
        u = res.u
        ts.append(t)
        xs.append(x)
        st.append(res.status)
        it.append(res.iterations)
        x = plant.step(x, u, mpc_cfg.Ts)
    return np.array(ts), np.array(xs), st, np.array(it)


def tracking_report() -> None:
    configs = {"paper": load("paper"), "fast": load("fast")}
    # Solver speed is not what is measured here: a generous time limit keeps machine load
    # from changing the outcome.
    configs = {k: (dataclasses.replace(m, time_limit=0.9 * m.Ts), e)
               for k, (m, e) in configs.items()}
    trajectories = [("circle", Circle(), [0.0, 1.0, -4.0]),
                    ("helix", Helix(), [0.0, 1.0, 0.0]),
                    ("complex helix", ComplexHelix(), [0.0, 0.0, 0.0])]
    print("Normalized RMSE [%] per axis (RMSE / range of the reference; / RMS of the reference"
          " for a constant axis), one period, start hovering at the reference's t = 0 point:")
    header = (f"{'trajectory':<14} {'config':<6} {'with disturbance [0.1]*4':>24}   "
              f"{'without disturbance':>24}")
    rows_pct, rows_mm = [], []
    for name, ref, p0 in trajectories:
        duration = 2.0 * math.pi / ref.omega
        for cname, (m, e) in configs.items():
            pct, mm = [], []
            for dist in (True, False):
                t, x, st, _ = closed_loop(m, e, ref, duration, p0 + [0.0] * 9, dist)
                met = tracking_metrics(t, x[:, :3], ref.sample_many(t).position)
                vals = [met[a]["nrmse_range_pct"] if met[a]["nrmse_range_pct"] is not None
                        else met[a]["nrmse_rms_pct"] for a in ("x", "y", "z")]
                bad = sum(s not in (MpcStatus.OK, MpcStatus.INACCURATE) for s in st)
                note = f" ({bad} fb)" if bad else ""
                pct.append(" ".join(f"{v:7.4f}" for v in vals) + note)
                mm.append(" ".join(f"{met[a]['rmse'] * 1e3:7.4f}" for a in ("x", "y", "z"))
                          + note)
            rows_pct.append(f"{name:<14} {cname:<6}   {pct[0]:>24}   {pct[1]:>24}")
            rows_mm.append(f"{name:<14} {cname:<6}   {mm[0]:>24}   {mm[1]:>24}")
    print(header)
    print("\n".join(rows_pct))
    print("RMSE [mm] per axis, same runs:")
    print(header)
    print("\n".join(rows_mm))

    print("\nStep (0,0,0) -> (3, 2, -5) with the paper's disturbance: overshoot [%], 2 % "
          "settling time [s], max tilt [rad]")
    target = (3.0, 2.0, -5.0)
    for cname, (m, e) in configs.items():
        t, x, _, it = closed_loop(m, e, Setpoint(position=target), 30.0, [0.0] * 12)
        parts = []
        for j, a in enumerate("xyz"):
            sm = step_metrics(t, x[:, j], target[j], 0.0)
            parts.append(f"{a}: {sm['overshoot_pct']:5.2f} % / {sm['settling_time']:5.2f} s")
        print(f"  {cname:<6} " + "  ".join(parts)
              + f"  tilt {np.abs(x[:, 6:8]).max():.3f}  iterations p50 {np.median(it):.0f}"
                f" max {it.max()}")

    print("\nOffset-free: hover at (3, 2, -5) under [0.1]*4 for 40 s, max |position error| "
          "over the last 5 s [mm]")
    for cname, (m, e) in configs.items():
        cells = []
        for kind in ("input", "acceleration", "none"):
            t, x, _, _ = closed_loop(m, dataclasses.replace(e, disturbance_model=kind),
                                     Setpoint(position=target), 40.0, list(target) + [0.0] * 9)
            err = np.abs(x[t > t[-1] - 5.0, :3] - target).max() * 1e3
            cells.append(f"{kind}: {err:.3g}")
        print(f"  {cname:<6} " + "   ".join(cells))

    print("\nSoft tilt limits |phi|, |theta| <= L on the step to (3, 2, -5), no disturbance: max "
          "true tilt [rad], max predicted slack [rad], iterations p50 / max, non-OK steps")
    for cname, lim in (("paper", 0.04), ("fast", 0.15)):
        m, e = configs[cname]
        for rho in (100.0, 1000.0):
            cfg = dataclasses.replace(m, soft_limits={"phi": [-lim, lim], "theta": [-lim, lim]},
                                      soft_penalty=rho)
            model = hover_model(PARAMS, cfg.Ts)
            ctrl = MpcController(model, cfg, PARAMS)
            plant = Plant(PARAMS, dt_internal=min(1e-3, cfg.Ts / 10))
            x = np.zeros(12)
            tilt, slack, its, bad = 0.0, 0.0, [], 0
            for k in range(int(round(15.0 / cfg.Ts))):
                res = ctrl.update(k * cfg.Ts, x, Setpoint(position=target))
                slack = max(slack, res.soft_violation if math.isfinite(res.soft_violation)
                            else 0.0)
                its.append(res.iterations)
                bad += res.status not in (MpcStatus.OK, MpcStatus.INACCURATE)
                x = plant.step(x, res.u, cfg.Ts)
                tilt = max(tilt, np.abs(x[6:8]).max())
            print(f"  {cname:<6} L = {lim:4.2f}  rho = {rho:6.0f}: tilt {tilt:.4f}  slack "
                  f"{slack:.4f}  iterations {np.median(its):.0f} / {max(its)}  non-OK {bad}")

    print("\nMotor constraints on the fast config, step to (3, 2, -5) with the disturbance: "
          "overshoot [%] x, y, z")
    for mc in (False, True):
        m, e = configs["fast"]
        t, x, _, it = closed_loop(dataclasses.replace(m, motor_constraints=mc), e,
                                  Setpoint(position=target), 30.0, [0.0] * 12)
        ov = [step_metrics(t, x[:, j], target[j], 0.0)["overshoot_pct"] for j in range(3)]
        print(f"  motor_constraints={mc!s:<5}: " + " ".join(f"{v:5.1f}" for v in ov)
              + f"  iterations p50 {np.median(it):.0f} max {it.max()}")

    print("\nLarge steps from hover at the origin (fast config), 30 s: final error [m], max "
          "speed [m/s], max tilt [rad]")
    m, e = configs["fast"]
    for gov in (5.0, 0.0):
        for tgt in ((5.0, 0.0, -100.0), (30.0, -20.0, -40.0), (-50.0, 50.0, -10.0)):
            try:
                t, x, _, _ = closed_loop(dataclasses.replace(m, max_reference_distance=gov), e,
                                         Setpoint(position=tgt), 30.0, [0.0] * 12, False)
                print(f"  governor {gov:3.0f} m  target {tgt}: final error "
                      f"{np.abs(x[-1, :3] - tgt).max():.3g}  speed "
                      f"{np.abs(x[:, 3:6]).max():5.1f}  tilt {np.abs(x[:, 6:8]).max():.2f}")
            except ModelValidityError:
                print(f"  governor {gov:3.0f} m  target {tgt}: diverged (plant left |theta| "
                      "< pi/2)")


def design_report() -> None:
    """The measurements behind the design choices quoted in docs/controller.md."""
    paper, paper_est = load("paper")
    fast, fast_est = load("fast")
    gen = {"paper": dataclasses.replace(paper, time_limit=0.9 * paper.Ts),
           "fast": dataclasses.replace(fast, time_limit=0.9 * fast.Ts)}
    circle, target = Circle(), (3.0, 2.0, -5.0)
    on_circle = [0.0, 1.0, -4.0] + [0.0] * 9

    def nrmse(cfg, est, ref=circle, dist=True):
        t, x, _, _ = closed_loop(cfg, est, ref, 2.0 * math.pi / ref.omega, on_circle, dist)
        met = tracking_metrics(t, x[:, :3], ref.sample_many(t).position)
        return [met[a]["nrmse_range_pct"] if met[a]["nrmse_range_pct"] is not None
                else met[a]["nrmse_rms_pct"] for a in ("x", "y", "z")]

    def step(cfg, est, seconds=15.0):
        try:
            t, x, _, it = closed_loop(cfg, est, Setpoint(position=target), seconds, [0.0] * 12)
        except ModelValidityError as exc:
            return f"diverged ({str(exc).split(' at t = ')[-1].split(' s')[0]} s)"
        ov = [step_metrics(t, x[:, j], target[j], 0.0)["overshoot_pct"] for j in range(3)]
        return (f"overshoot {ov[0]:5.1f} {ov[1]:5.1f} {ov[2]:5.1f} %, tilt "
                f"{np.abs(x[:, 6:8]).max():.2f}, iterations p50 {np.median(it):.0f} max "
                f"{it.max()}")

    print("Estimator disturbance_noise, paper config, circle with [0.1]*4: normalized RMSE %")
    for dn in (1e-4, 1e-2, 1e-1):
        v = nrmse(gen["paper"], dataclasses.replace(paper_est, disturbance_noise=dn))
        print(f"  {dn:g}: " + " ".join(f"{a:6.3f}" for a in v))

    print("\nFast config variants, step to (3, 2, -5) with the disturbance:")
    matlab = dataclasses.replace(gen["fast"], output_weights=(1, 1, 1, 1),
                                 velocity_weights=(0, 0, 0), input_weights=(0, 0, 0, 0),
                                 input_rate_weights=(0.1,) * 4)
    model = hover_model(PARAMS, fast.Ts)
    first = MpcController(model, matlab, PARAMS).update(0.0, np.zeros(12),
                                                        Setpoint(position=target))
    print(f"  MATLAB weights at 50 Hz: first move u = {np.round(first.u, 2)}; "
          + step(matlab, fast_est))
    output_only = dataclasses.replace(gen["fast"], output_weights=(1, 1, 1, 1),
                                      velocity_weights=(0, 0, 0))
    variants = (("as configured", gen["fast"]),
                ("input weight u1 = 0.1", dataclasses.replace(
                    gen["fast"], input_weights=(0.1,) + tuple(fast.input_weights[1:]))),
                ("no terminal cost", dataclasses.replace(gen["fast"], terminal_cost=False)),
                ("Wy 1, no velocity term", output_only),
                ("  ... no terminal cost", dataclasses.replace(output_only,
                                                               terminal_cost=False)),
                ("OSQP scaling 10", dataclasses.replace(gen["fast"], scaling=10)),
                ("check_termination 10", dataclasses.replace(gen["fast"],
                                                             check_termination=10)))
    for label, cfg in variants:
        print(f"  {label:<22}: step: " + step(cfg, fast_est))
        try:
            v = nrmse(cfg, fast_est)
            _, _, _, it = closed_loop(cfg, fast_est, circle, 20.0, on_circle)
            print(f"  {'':<22}  circle: normalized RMSE " + " ".join(f"{a:.3f}" for a in v)
                  + f" %, iterations (first 20 s) p50 {np.median(it):.0f} p99 "
                    f"{np.percentile(it, 99):.0f} max {it.max()}")
        except ModelValidityError as exc:
            print(f"  {'':<22}  circle: diverged ({str(exc).split(' at t = ')[-1][:8]} s)")

    print("\nPaper config, large steps from the origin (no governor), 30 s:")
    for tgt in ((30.0, -20.0, -40.0), (100.0, -80.0, -200.0)):
        try:
            t, x, _, _ = closed_loop(gen["paper"], paper_est, Setpoint(position=tgt), 30.0,
                                     [0.0] * 12, False)
            print(f"  {tgt}: final error {np.abs(x[-1, :3] - tgt).max():.3g} m, tilt "
                  f"{np.abs(x[:, 6:8]).max():.2f}")
        except ModelValidityError:
            print(f"  {tgt}: diverged (plant left |theta| < pi/2)")


def parts_report(steps: int = 1500) -> None:
    """CPU time (thread_time) of each part of a step, p50, fast configuration on the circle,
    both backends (each part wrapped in a timer: about 1 us of it is the wrapper)."""
    fast, fast_est = load("fast")
    print(f"per part, p50 thread time [us], fast configuration, circle, {steps} steps, load "
          f"average {os.getloadavg()[0]:.1f}")
    for solver in ("daqp", "osqp"):
        cfg = dataclasses.replace(fast, solver=solver)
        model, est, plant, sensor, ref, x, _ = _setup(cfg, fast_est, "circle", steps * cfg.Ts)
        ctrl = _controllers(model, cfg)[solver]
        times: dict[str, list[float]] = {}

        def timed(obj, name, label):
            f = getattr(obj, name)

            def wrapper(*a, **k):
                c0 = time.thread_time()
                out = f(*a, **k)
                times.setdefault(label, []).append(time.thread_time() - c0)
                return out
            setattr(obj, name, wrapper)

        timed(est, "update", "estimator.update")
        timed(ctrl._targets, "preview", "targets.preview (with the sampling)")
        if solver == "daqp":
            timed(ctrl._solver, "solve_step", "solver solve_step")
        else:
            timed(ctrl._targets, "steady", "targets.steady")
            timed(ctrl._qp, "set_step", "qp.set_step")
            timed(ctrl._solver, "load", "solver load")
            timed(ctrl._solver, "solve", "solver solve")
        timed(ctrl, "_apply_plan", "_apply_plan (plan, result)")
        u, total = model.u_op.copy(), []
        for k in range(steps):
            t = k * cfg.Ts
            y = sensor.measure(x, t)
            c0 = time.thread_time()
            x_hat = est.update(u, y)
            u = ctrl.update(t, x_hat, ref, est.d_hat, est.disturbance_model).u
            total.append(time.thread_time() - c0)
            x = plant.step(x, u, cfg.Ts)
        print(f"  {solver}: " + ", ".join(f"{k} {np.median(v[2:]) * 1e6:.1f}"
                                         for k, v in times.items())
              + f"; step {np.median(total[2:]) * 1e6:.1f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=("circle", "step", "both"), default="both")
    parser.add_argument("--no-cvxpy", action="store_true", help="skip the CVXPY baseline")
    parser.add_argument("--steps", type=int, default=1000,
                        help="timed steps per case (default 1000)")
    parser.add_argument("--quick", action="store_true",
                        help="only the fast configuration N = M = 30 (the targets' case)")
    parser.add_argument("--tracking", action="store_true",
                        help="print the closed-loop quality figures instead of timings")
    parser.add_argument("--design", action="store_true",
                        help="print the measurements behind the design choices")
    parser.add_argument("--parts", action="store_true",
                        help="print the CPU time of each part of a step (both backends)")
    args = parser.parse_args(argv)
    if args.parts:
        parts_report()
        return
    if args.tracking:
        tracking_report()
        return
    if args.design:
        design_report()
        return
    paper, paper_est = load("paper")
    fast, fast_est = load("fast")
    cases = [("fast  Ts.02 N30 M30", fast, fast_est),
             ("paper Ts.25 N30 M2", paper, paper_est),
             ("fast  Ts.02 N50 M50", dataclasses.replace(fast, N=50, M=50), fast_est)]
    if args.quick:
        cases = cases[:1]
    import osqp
    import platform
    print(f"python {platform.python_version()}, numpy {np.__version__}, osqp {osqp.__version__}"
          f", daqp {importlib.metadata.version('daqp')}, "
          f"{platform.processor() or platform.machine()}"
          f", load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    with_cvxpy = not args.no_cvxpy and have_cvxpy()
    if not args.no_cvxpy and not with_cvxpy:
        print("cvxpy is not importable: the CVXPY column (and the >= 20x target) is skipped; "
              "requirements-bench.txt pins it (e.g. pip install --target DIR cvxpy, then "
              "PYTHONPATH=DIR; see this script's docstring)")
    scenarios = ("circle", "step") if args.scenario == "both" else (args.scenario,)
    for scenario in scenarios:
        print(f"--- scenario: {scenario} (paper's input disturbance [0.1]*4, Kalman 'input')")
        for label, m, e in cases:
            run_case(label, m, e, scenario, args.steps * m.Ts, with_cvxpy)


if __name__ == "__main__":
    main()
