"""Benchmark: one controller step (Kalman update + QP update + OSQP solve + extraction).

For each configuration the closed loop (nonlinear plant, paper's constant input disturbance)
runs a scenario; every step's ``estimator.update`` + ``controller.update`` wall time is
measured with ``time.perf_counter``. At the same states the same MPC formulated with CVXPY
(parameters, OSQP backend, same tolerances, warm start) is solved as the baseline, and the
difference between the two first moves is reported.

Run from the repository root::

    /tmp/v0/bin/python bench/bench_controller.py            # all cases, with CVXPY
    /tmp/v0/bin/python bench/bench_controller.py --no-cvxpy --scenario step

Numbers depend on the machine and its load; docs/controller.md lists what was measured.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc.estimator import EstimatorConfig, KalmanEstimator  # noqa: E402
from quad_mpc.linearization import (disturbance_matrices, hover_model,  # noqa: E402
                                    mixer_inverse_matrix)
from quad_mpc.mpc import MpcConfig, MpcController  # noqa: E402
from quad_mpc.trajectories import Circle, Setpoint  # noqa: E402
from quad_sim.params import VehicleParams  # noqa: E402
from quad_sim.plant import Plant  # noqa: E402
from quad_sim.sensor import Sensor  # noqa: E402
from quad_sim.state import NU, NX, PSI, STATE_NAMES  # noqa: E402

PARAMS = VehicleParams()


def _wrap(a):
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


class CvxpyMpc:
    """The same MPC as :class:`quad_mpc.mpc.MpcController`, written with CVXPY parameters.

    Same decision variables, cost, constraints, targets, governor and re-centring; solved by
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

        self.x0 = cp.Parameter(n)
        self.w = cp.Parameter(n)
        self.r = cp.Parameter((N, ny))
        self.du_prev = cp.Parameter(m)
        X = cp.Variable((N, n))
        V = cp.Variable((M, m))
        self.X, self.V = X, V
        cons = [X[0] == ad @ self.x0 + bd @ V[0] + self.w]
        if N > 1:
            cons.append(X[1:] == X[:-1] @ ad.T + V[self.block[1:]] @ bd.T
                        + np.ones((N - 1, 1)) @ cp.reshape(self.w, (1, n), order="C"))
        cons += [V >= lb - model.u_op, V <= ub - model.u_op]
        if cfg.motor_constraints:
            minv = mixer_inverse_matrix(params) / params.omega_max ** 2
            base = minv @ model.u_op
            cons += [V @ minv.T >= -base, V @ minv.T <= 1.0 - base]
        cost = cp.sum_squares(cp.multiply(X @ ct.T - self.r, np.tile(wy, (N, 1))))
        if np.any(wu > 0):
            self.u_ref = cp.Parameter((N, m))
            cost += cp.sum_squares(cp.multiply(V[self.block] - self.u_ref, np.tile(wu, (N, 1))))
        else:
            self.u_ref = None
        cost += cp.sum_squares(cp.multiply(V[0] - self.du_prev, wdu))
        if M > 1:
            cost += cp.sum_squares(cp.multiply(V[1:] - V[:-1], np.tile(wdu, (M - 1, 1))))
        if cfg.terminal_cost:
            a = np.block([[ad, bd], [np.zeros((m, n)), np.eye(m)]])
            b = np.vstack([bd, np.eye(m)])
            q = scipy.linalg.block_diag(ct.T @ np.diag(wy ** 2) @ ct, np.diag(wu ** 2))
            rr = np.diag(np.maximum(wdu ** 2, 1e-8))
            p = scipy.linalg.solve_discrete_are(a, b, q, rr)
            t = p - q
            evals, evecs = np.linalg.eigh(0.5 * (t + t.T))
            root = (evecs * np.sqrt(np.clip(evals, 0.0, None))).T
            self.xi_end = cp.Parameter(n + m)
            cost += cp.sum_squares(root @ (cp.hstack([X[N - 1], V[M - 1]]) - self.xi_end))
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
                                time_limit=cfg.time_limit, check_termination=cfg.check_termination,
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
        self.x0.value, self.w.value, self.r.value = dx0, w, r
        self.du_prev.value = self.u_prev - model.u_op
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
        if self.problem.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"CVXPY/OSQP status {self.problem.status}")
        u = np.clip(self.V.value[0] + model.u_op, self.lb, self.ub)
        self.u_prev = u
        return u


def load(name: str) -> tuple[MpcConfig, EstimatorConfig]:
    data = yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text())
    return MpcConfig.from_mapping(data["mpc"]), EstimatorConfig.from_mapping(data["estimator"])


def run_case(label, mpc_cfg, est_cfg, scenario, duration, with_cvxpy):
    model = hover_model(PARAMS, mpc_cfg.Ts)
    est = KalmanEstimator(model, est_cfg)
    ctrl = MpcController(model, mpc_cfg, PARAMS)
    base = CvxpyMpc(model, mpc_cfg, PARAMS) if with_cvxpy else None
    plant = Plant(PARAMS, dt_internal=min(1e-3, mpc_cfg.Ts / 10),
                  input_disturbances=[{"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}])
    sensor = Sensor()
    if scenario == "circle":
        ref = Circle()
        x = np.array([0.0, 1.0, -4.0] + [0.0] * 9)
    else:
        ref = Setpoint(position=(3.0, 2.0, -5.0))
        x = np.zeros(12)
    est.reset(x)
    u_prev = model.u_op.copy()
    steps = int(round(duration / mpc_cfg.Ts))
    wall, osqp_time, iters, base_wall, du = [], [], [], [], []
    for k in range(steps):
        t = k * mpc_cfg.Ts
        y = sensor.measure(x, t)
        t0 = time.perf_counter()
        x_hat = est.update(u_prev, y)
        res = ctrl.update(t, x_hat, ref, est.d_hat, est.disturbance_model)
        wall.append(time.perf_counter() - t0)
        osqp_time.append(res.solve_time)
        iters.append(res.iterations)
        if base is not None:
            t1 = time.perf_counter()
            u_base = base.update(t, x_hat, ref, est.d_hat, est.disturbance_model)
            base_wall.append(time.perf_counter() - t1)
            du.append(np.abs(u_base - res.u).max())
            base.u_prev = res.u          # both continue from the input actually applied
        u_prev = res.u
        x = plant.step(x, res.u, mpc_cfg.Ts)
    skip = 2                              # first solves include one-off work (factorisation)
    wall, osqp_time, iters = (np.array(a[skip:]) for a in (wall, osqp_time, iters))
    q = lambda a: (np.percentile(a, 50) * 1e3, np.percentile(a, 99) * 1e3, a.max() * 1e3)
    p50, p99, mx = q(wall)
    line = (f"{label:<22} {steps:>5} steps | step p50 {p50:6.3f}  p99 {p99:6.3f}  max {mx:6.2f} ms"
            f" | OSQP p50 {np.percentile(osqp_time, 50) * 1e3:6.3f} ms | iter p50 "
            f"{np.percentile(iters, 50):4.0f} p99 {np.percentile(iters, 99):5.0f} max "
            f"{iters.max():5.0f}")
    if base is not None:
        bw = np.array(base_wall[skip:])
        b50, b99, bmx = q(bw)
        line += (f"\n{'':<22} {'CVXPY':>11} | step p50 {b50:6.3f}  p99 {b99:6.3f}  max {bmx:6.2f}"
                 f" ms | speed-up p50 {b50 / p50:5.1f}x  p99 {b99 / p99:5.1f}x | max |du| "
                 f"{max(du[skip:]):.2e}")
    print(line, flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=("circle", "step", "both"), default="both")
    parser.add_argument("--no-cvxpy", action="store_true", help="skip the CVXPY baseline")
    parser.add_argument("--steps", type=int, default=1000,
                        help="timed steps per case (default 1000)")
    args = parser.parse_args(argv)
    paper, paper_est = load("paper")
    fast, fast_est = load("fast")
    cases = [("paper Ts.25 N30 M2", paper, paper_est),
             ("fast  Ts.02 N30 M30", fast, fast_est),
             ("fast  Ts.02 N50 M50", dataclasses.replace(fast, N=50, M=50), fast_est)]
    import osqp
    import platform
    print(f"python {platform.python_version()}, numpy {np.__version__}, osqp {osqp.__version__}"
          f", {platform.processor() or platform.machine()}")
    scenarios = ("circle", "step") if args.scenario == "both" else (args.scenario,)
    for scenario in scenarios:
        print(f"--- scenario: {scenario} (paper's input disturbance [0.1]*4, Kalman 'input')")
        for label, m, e in cases:
            run_case(label, m, e, scenario, args.steps * m.Ts, not args.no_cvxpy)


if __name__ == "__main__":
    main()
