"""Nonlinear MPC: CasADi + IPOPT, multiple shooting with RK4 of the plant's vector field.

The optimality reference for the LTV MPC: same cost, targets, input box, per-motor rows, soft
limits and fallback (:mod:`quad_mpc.mpc.tracking`), but the prediction integrates the
nonlinear model (:func:`quad_mpc.mpc.symbolic.vector_field`, one RK4 step per sample) and
IPOPT solves the NLP to convergence, warm-started from the previous solution shifted by one
step. An NLP that does not converge is a failed solve: the fallback ladder (shifted plan, then
LQR) takes over and ``solver_status`` says ``ipopt: <return status>``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.symbolic import ND_ACC, casadi_module, rk4_step, vector_field
from quad_mpc.mpc.tracking import TrackingController
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX

#: IPOPT return statuses taken as a solution (the second one: "acceptable", INACCURATE).
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class NmpcController(TrackingController):
    """Nonlinear MPC (see module docstring); verbs and result as :class:`MpcController`.

    Parameters
    ----------
    model : LinearModel
        Hover model (terminal weight, LQR fallback, disturbance maps).
    config : MpcConfig
        ``max_iter`` bounds IPOPT's iterations; ``time_limit`` its CPU time unless
        deterministic.
    params : VehicleParams

    Raises
    ------
    ConfigError
        CasADi or its IPOPT plugin missing, or inconsistent settings.
    """

    def __init__(self, model: LinearModel, config: MpcConfig, params: VehicleParams,
                 ipopt_options: dict[str, Any] | None = None) -> None:
        super().__init__(model, config, params)
        ca = casadi_module()
        if not ca.has_nlpsol("ipopt"):
            raise ConfigError("mpc.model 'nmpc' needs CasADi's IPOPT plugin, which this "
                              "CasADi build lacks; install the PyPI wheel of casadi")
        N, n, m, ts = config.N, NX, NU, config.Ts
        nlim = len(self.soft)
        f = vector_field(params)
        X, U, S = ca.SX.sym("X", n, N + 1), ca.SX.sym("U", m, N), ca.SX.sym("S", max(nlim, 1), N)
        x0, u_prev = ca.SX.sym("x0", n), ca.SX.sym("u_prev", m)
        x_ref, u_ref = ca.SX.sym("x_ref", n, N), ca.SX.sym("u_ref", m, N)
        xi_ref, p_t = ca.SX.sym("xi_ref", n + m), ca.SX.sym("p_t", n + m, n + m)
        d_in, d_acc = ca.SX.sym("d_in", m), ca.SX.sym("d_acc", ND_ACC)
        bounds = ca.SX.sym("soft_bounds", max(nlim, 1), 2)
        q = ca.DM(self.weights.q_state)
        wu2, wdu2 = ca.DM(self.weights.wu2), ca.DM(self.weights.wdu2)
        cost = 0
        g = [X[:, 0] - x0]
        lbg, ubg = [np.zeros(n)], [np.zeros(n)]
        u_last = u_prev
        minv = ca.DM(self.motor_matrix)
        for i in range(N):
            g.append(X[:, i + 1] - rk4_step(f, X[:, i], U[:, i], d_in, d_acc, ts))
            lbg.append(np.zeros(n))
            ubg.append(np.zeros(n))
            e = X[:, i + 1] - x_ref[:, i]
            cost += ca.mtimes([e.T, q, e])
            du = U[:, i] - u_ref[:, i]
            cost += ca.dot(wu2, du * du)
            dd = U[:, i] - u_last
            cost += ca.dot(wdu2, dd * dd)
            u_last = U[:, i]
            if config.motor_constraints:
                g.append(ca.mtimes(minv, U[:, i]))
                lbg.append(np.zeros(m))
                ubg.append(np.ones(m))
            for k, (j, lo, hi) in enumerate(self.soft):
                if not math.isinf(lo):
                    g.append(X[j, i + 1] + S[k, i] - bounds[k, 0])
                    lbg.append(np.zeros(1))
                    ubg.append(np.full(1, np.inf))
                if not math.isinf(hi):
                    g.append(X[j, i + 1] - S[k, i] - bounds[k, 1])
                    lbg.append(np.full(1, -np.inf))
                    ubg.append(np.zeros(1))
        xi = ca.vertcat(X[:, N], U[:, N - 1]) - xi_ref
        cost += ca.mtimes([xi.T, p_t, xi])
        if nlim:
            cost += config.soft_penalty * ca.sum1(ca.sum2(S))
        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(S))
        p = ca.vertcat(x0, u_prev, ca.vec(x_ref), ca.vec(u_ref), xi_ref, ca.vec(p_t), d_in,
                       d_acc, ca.vec(bounds))
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": config.max_iter, "ipopt.warm_start_init_point": "yes",
                "ipopt.tol": 1e-6}
        opts.update(ipopt_options or {})
        self._solver = ca.nlpsol("nmpc", "ipopt", {"x": w, "p": p, "f": cost,
                                                   "g": ca.vertcat(*g)}, opts)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        nw = w.shape[0]
        lbx, ubx = np.full(nw, -np.inf), np.full(nw, np.inf)
        nx_all = n * (N + 1)
        lbx[nx_all:nx_all + m * N] = np.tile(self._u_lb, N)
        ubx[nx_all:nx_all + m * N] = np.tile(self._u_ub, N)
        lbx[nx_all + m * N:] = 0.0
        self._lbx, self._ubx = lbx, ubx
        self._nw, self._nx_all, self._nlim = nw, nx_all, nlim
        self._ca = ca

    def _forget(self) -> None:
        self._lam_x = self._lam_g = None

    def _solve(self, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
               xi_ref: np.ndarray, p_term: np.ndarray, d_in: np.ndarray, d_acc: np.ndarray,
               guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[Any, Any, tuple]:
        N, n, m = self.config.N, NX, NU
        bounds = np.zeros((max(self._nlim, 1), 2))
        for k, (j, lo, hi) in enumerate(self.soft):
            shift = self._origin[j] if j < 3 else 0.0   # positions are relative to x_hat
            bounds[k] = (lo - shift, hi - shift)
        p = np.concatenate([x0, self._u_prev, x_ref.T.ravel(order="F"),
                            u_ref.T.ravel(order="F"), xi_ref, p_term.ravel(order="F"), d_in,
                            d_acc, bounds.ravel(order="F")])
        w0 = np.zeros(self._nw)
        w0[:self._nx_all] = guess_x.ravel()
        w0[self._nx_all:self._nx_all + m * N] = guess_u.ravel()
        args = dict(x0=w0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        if getattr(self, "_lam_x", None) is not None:
            args.update(lam_x0=self._lam_x, lam_g0=self._lam_g)
        start = time.perf_counter()
        sol = self._solver(**args)
        elapsed = time.perf_counter() - start
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", 0))
        text = f"ipopt: {status}"
        z = np.asarray(sol["x"]).ravel()
        if status not in CONVERGED or not np.all(np.isfinite(z)):
            return None, None, (text, iters, elapsed, math.nan, False, math.nan)
        self._lam_x, self._lam_g = sol["lam_x"], sol["lam_g"]
        states = z[:self._nx_all].reshape(N + 1, n)
        inputs = z[self._nx_all:self._nx_all + m * N].reshape(N, m).copy()
        soft = float(z[self._nx_all + m * N:].max()) if self._nlim else 0.0
        return states, inputs, (text, iters, elapsed, float(sol["f"]),
                                status == CONVERGED[0], max(soft, 0.0))


__all__ = ["CONVERGED", "NmpcController"]
