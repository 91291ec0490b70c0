"""The LTV MPC's QP condensed onto the moves each step and solved by DAQP (``mpc.solver: daqp``).

The sparse LTV QP (:mod:`quad_mpc.mpc.ltv`) changes its dynamics blocks every step, so OSQP
refactors its KKT matrix and then iterates (measured 0.8 ms p50 per solve on the development
machine, most of the 2 ms step budget). Here the states are eliminated instead, with the moves
in the rotor fractions ``r_i = motor_matrix u_i`` (``u_i = K r_i``) when the motor rows are on::

    X = G R + h,   G[i, j] = Ad_i .. Ad_{j+1} Bd_j K (j <= i),   h_i = Ad_i h_{i-1} + c_i

which leaves a dense QP in the 4 N moves R alone::

    min 1/2 R^T H R + f^T R   s.t.  0 <= R <= 1 (simple bounds),  soft rows lo <= S R + s_h <= hi
    H = 2 (Gs^T Gs + Gt^T P_T Gt) + Kb^T H_u Kb,   Gs = (I (x) L_Q) G,  Gt = [G_N; K E_{N-1}]

with ``Q = L_Q^T L_Q`` (the stage weight has 7 non-zero entries, so Gs has 7 rows per step),
``H_u`` the constant input and move weights, and the soft rows the rows of G of the limited
states (the input box is implied by the rotor limits for this vehicle; where it is not, its
rows are added). A step after an unconstrained one first tries the unconstrained optimum (one
Cholesky solve); when it breaks a bound or a soft limit, or when the last step had an active
bound, DAQP is called, first without the soft rows (they rarely bind, and DAQP's update costs
grow with the rows), then with them if that solution breaks one, each from its previous
working set. The soft limits are DAQP soft constraints with the linear
penalty of the sparse QP and the tiny quadratic one of :mod:`quad_mpc.mpc.dense`.
"""

from __future__ import annotations

import math
import time
from typing import Any

import daqp
import numpy as np
import scipy.linalg
import scipy.linalg.blas

from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.dense import DAQP_INF, EXIT_STATUS, SOFT_QUADRATIC
from quad_sim.state import NU, NX

#: DAQP's sense flag of a soft constraint.
_SOFT = 8


class CondensedLtvQp:
    """The dense LTV QP of one step (see module docstring).

    Parameters
    ----------
    config : MpcConfig
    q_state : ndarray, shape (12, 12)
        Stage weight on the states (positive semi-definite).
    wu2, wdu2 : ndarray, shape (4,)
        Squared input and move weights.
    soft : list of (state index, lower, upper)
        Soft state limits (absolute; positions are shifted to the step's origin).
    motor_matrix : ndarray, shape (4, 4)
        Rows ``0 <= motor_matrix @ u <= 1`` when ``config.motor_constraints``.
    u_lb, u_ub : ndarray, shape (4,)
        Input box.

    Notes
    -----
    The schema requires an input or a move weight > 0 on every input, so the condensed
    Hessian is positive definite.
    """

    def __init__(self, config: MpcConfig, q_state: np.ndarray, wu2: np.ndarray,
                 wdu2: np.ndarray, soft: list[tuple[int, float, float]],
                 motor_matrix: np.ndarray, u_lb: np.ndarray, u_ub: np.ndarray) -> None:
        N, n, m = config.N, NX, NU
        self.config = config
        self._N, self._nv = N, N * m
        nv = self._nv
        lam, vec = np.linalg.eigh(q_state)
        keep = lam > 1e-12 * max(lam.max(), 1.0)
        self._lq = np.sqrt(lam[keep])[:, None] * vec[:, keep].T      # (k, 12), Q = Lq^T Lq
        self._wu2, self._wdu2 = wu2, wdu2
        hu = np.zeros((N, m, N, m))
        for j in range(N):
            hu[j, :, j, :] = np.diag(wu2 + wdu2 * (2.0 if j < N - 1 else 1.0))
            if j < N - 1:
                hu[j, :, j + 1, :] = hu[j + 1, :, j, :] = -np.diag(wdu2)
        self._g = np.zeros((N * n, nv))
        self._h = np.zeros((N, n))
        # With the motor rows the QP is condensed and solved in the rotor fractions
        # r = motor_matrix u (u = K r): the rotor limits 0 <= r <= 1 become DAQP's simple
        # bounds (no rows), and the input box needs rows only where they do not imply it.
        # Without them r = u (K = I) and the box is the simple bounds.
        self._rotor = bool(config.motor_constraints)
        rows_a, lo, hi = [], [], []
        if self._rotor:
            k = np.linalg.inv(motor_matrix)
            implied_lo, implied_hi = np.minimum(k, 0.0).sum(1), np.maximum(k, 0.0).sum(1)
            tol = 1e-9 * (u_ub - u_lb)
            need = (u_lb > implied_lo + tol) | (u_ub < implied_hi - tol)
            if need.any():
                rows_a.append(np.kron(np.eye(N), k[need]))
                lo.append(np.tile(u_lb[need], N))
                hi.append(np.tile(u_ub[need], N))
            self._simple_lo, self._simple_hi = np.zeros(nv), np.ones(nv)
        else:
            k = np.eye(m)
            self._simple_lo, self._simple_hi = np.tile(u_lb, N), np.tile(u_ub, N)
        self._k = k
        kb = np.kron(np.eye(N), k)
        self._h_u = kb.T @ (2.0 * hu.reshape(nv, nv)) @ kb
        self._fixed_a = np.vstack(rows_a) if rows_a else np.zeros((0, nv))
        self._fixed_lo = np.concatenate(lo) if lo else np.zeros(0)
        self._fixed_hi = np.concatenate(hi) if hi else np.zeros(0)
        rows = [(i * n + j, lo_, hi_) for j, lo_, hi_ in soft for i in range(N)]
        self._soft_rows = np.array([r for r, _, _ in rows], dtype=int)
        self._soft_state = np.array([r % n for r, _, _ in rows], dtype=int)
        self._soft_lo = np.array([lo_ for _, lo_, _ in rows], dtype=float)
        self._soft_hi = np.array([hi_ for _, _, hi_ in rows], dtype=float)
        self._n_soft = len(rows)
        # Two DAQP problems: without the soft rows (tried first: their limits rarely bind, and
        # DAQP's update costs grow with the rows) and with them.
        self._models: list[Any] = [None, None]
        self._cold = [True, True]
        self._settings = {"iter_limit": config.max_iter, "time_limit": config.time_limit}

    def cold_start(self) -> None:
        """Start the next DAQP solves from empty working sets."""
        self._cold = [True, True]

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only (on) or also by ``config.time_limit``."""
        self._settings["time_limit"] = 0.0 if on else self.config.time_limit
        for model in self._models:
            if model is not None:
                model.settings = dict(self._settings)

    @property
    def size(self) -> tuple[int, int, int]:
        """(variables, constraints incl. simple bounds, entries of the constraint rows) of the
        problem with the soft rows."""
        rows = self._fixed_a.shape[0] + self._n_soft
        return self._nv, self._nv + rows, rows * self._nv

    def solve(self, x0: np.ndarray, ad: np.ndarray, bd: np.ndarray, c: np.ndarray,
              x_ref: np.ndarray, u_ref: np.ndarray, xi_ref: np.ndarray, p_term: np.ndarray,
              u_prev: np.ndarray, origin_shift: np.ndarray
              ) -> tuple[np.ndarray | None, np.ndarray | None, tuple]:
        """Condense and solve one step.

        Parameters
        ----------
        x0 : ndarray, shape (12,)
            Current state (positions relative to the step's origin).
        ad, bd, c : ndarray, shapes (N, 12, 12), (N, 12, 4), (N, 12)
            ``x_{i+1} = ad[i] x_i + bd[i] u_i + c[i]``.
        x_ref, u_ref : ndarray, shapes (N, 12), (N, 4)
        xi_ref : ndarray, shape (16,)
        p_term : ndarray, shape (16, 16)
        u_prev : ndarray, shape (4,)
        origin_shift : ndarray, shape (12,)
            Subtracted from the absolute soft limits (the origin's position, zero elsewhere).

        Returns
        -------
        states (N+1, 12) or None, inputs (N, 4) or None, info
            ``info = (status, iterations, solve_time, cost, accurate, soft_violation)``.
        """
        t0 = time.perf_counter()
        N, n, m, nv = self._N, NX, NU, self._nv
        k = self._k
        g, h = self._g, self._h
        bk = bd @ k if self._rotor else bd                     # x_{i+1} = ... + bd K r_i
        h[0] = ad[0] @ x0 + c[0]
        g[:n, :m] = bk[0]
        for i in range(1, N):
            r, p = slice(i * n, (i + 1) * n), slice((i - 1) * n, i * n)
            g[r, :i * m] = ad[i] @ g[p, :i * m]
            g[r, i * m:(i + 1) * m] = bk[i]
            h[i] = ad[i] @ h[i - 1] + c[i]
        lq = self._lq
        gs = np.matmul(lq, g.reshape(N, n, nv)).reshape(-1, nv)    # (N k, nv)
        rs = ((h - x_ref) @ lq.T).ravel()
        gt = np.zeros((n + m, nv))
        gt[:n] = g[-n:]
        gt[n:, -m:] = k
        xi0 = np.concatenate([h[-1], np.zeros(m)]) - xi_ref
        pg = p_term @ gt
        # gs^T gs by a symmetric rank-k update (half the products of gs.T @ gs); gs.T is
        # Fortran-ordered, as BLAS wants it.
        upper = scipy.linalg.blas.dsyrk(2.0, gs.T)
        hess = upper + np.triu(upper, 1).T
        hess += 2.0 * (gt.T @ pg)
        hess += self._h_u
        lin_u = -2.0 * self._wu2 * u_ref                          # (N, 4), on u
        lin_u[0] -= 2.0 * self._wdu2 * u_prev
        f = 2.0 * (gs.T @ rs + pg.T @ xi0) + (lin_u @ k).ravel()
        const = float(rs @ rs + xi0 @ p_term @ xi0 + np.sum(self._wu2 * u_ref * u_ref)
                      + self._wdu2 @ (u_prev * u_prev))
        if not (math.isfinite(hess.sum()) and math.isfinite(f.sum())):
            return self._failed("not solved: non-finite condensed QP", 0, t0)
        soft = None
        if self._n_soft:
            soft_h = h.ravel()[self._soft_rows]
            soft = (g[self._soft_rows],
                    self._soft_lo - origin_shift[self._soft_state] - soft_h,
                    self._soft_hi - origin_shift[self._soft_state] - soft_h)
        iterations, flag = 0, 1
        # While a bound was active on the last step, it most likely still is: DAQP from that
        # working set directly (the unconstrained attempt would cost a Cholesky in vain).
        v = None
        if self._cold[0]:
            try:
                v = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(hess), f)
            except (np.linalg.LinAlgError, ValueError):
                return self._failed("not solved: condensed Hessian not positive definite", 0,
                                    t0)
        if v is not None and self._feasible(v, soft, simple=True):
            self._cold = [True, True]       # this step's working set is the empty one
        else:
            for stage in (0, 1) if self._n_soft else (0,):
                res = self._daqp_solve(stage, hess, f, soft)
                if res[0] is None:
                    return self._failed(res[1], res[2], t0)
                v, flag, its = res
                iterations += its
                if stage == 0 and self._n_soft and not self._feasible(v, soft, simple=False):
                    continue
                break
        x = (g @ v).reshape(N, n) + h
        violation = 0.0
        cost = float(0.5 * v @ (hess @ v) + f @ v + const)
        if self._n_soft:
            xs = soft[0] @ v
            s = np.maximum(np.maximum(soft[1] - xs, xs - soft[2]), 0.0)
            violation = float(s.max())
            cost += self.config.soft_penalty * float(s.sum())
        states = np.vstack([x0, x])
        inputs = v.reshape(N, m) @ k.T if self._rotor else v.reshape(N, m)
        return states, inputs, (EXIT_STATUS.get(flag, f"DAQP exit flag {flag}"), iterations,
                                time.perf_counter() - t0, cost, True, violation)

    def _feasible(self, v: np.ndarray, soft: Any, simple: bool) -> bool:
        """Whether ``v`` meets the soft limits and (``simple``) the simple bounds and fixed
        rows: for an optimum of a problem without them, it is then the solution."""
        if simple:
            if not ((v >= self._simple_lo).all() and (v <= self._simple_hi).all()):
                return False
            if self._fixed_a.shape[0]:
                w = self._fixed_a @ v
                if not ((w >= self._fixed_lo).all() and (w <= self._fixed_hi).all()):
                    return False
        if soft is not None:
            xs = soft[0] @ v
            if not ((xs >= soft[1]).all() and (xs <= soft[2]).all()):
                return False
        return bool(math.isfinite(v.sum()))

    def _daqp_solve(self, stage: int, hess: np.ndarray, f: np.ndarray, soft: Any) -> tuple:
        """DAQP on the problem without (stage 0) or with (1) the soft rows; ``(solution,
        exit flag, iterations)`` or ``(None, status, iterations)``."""
        nv, n_fixed = self._nv, self._fixed_a.shape[0]
        a, lo, hi = self._fixed_a, self._fixed_lo, self._fixed_hi
        sense = np.zeros(nv + n_fixed, dtype=np.intc)
        if stage == 1:
            a = np.vstack([a, soft[0]])
            lo = np.concatenate([lo, np.maximum(soft[1], -DAQP_INF)])
            hi = np.concatenate([hi, np.minimum(soft[2], DAQP_INF)])
            sense = np.concatenate([sense, np.full(self._n_soft, _SOFT, dtype=np.intc)])
        upper = np.concatenate([self._simple_hi, hi])
        lower = np.concatenate([self._simple_lo, lo])
        model = self._models[stage]
        if model is None:
            model = daqp.Model()
            model.settings = dict(self._settings)
            flag, _ = model.setup(hess, f, a, upper, lower, sense)
            if flag >= 0 and stage == 1:
                rho = np.full(len(upper), SOFT_QUADRATIC)
                w = np.zeros(len(upper))
                w[nv + n_fixed:] = self.config.soft_penalty
                model.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
            if flag >= 0:
                self._models[stage] = model
        else:
            data = dict(H=hess, f=f, bupper=upper, blower=lower)
            if a.shape[0]:
                data["A"] = a            # daqp's update refuses an A without rows
            if self._cold[stage]:
                data["sense"] = sense
            flag = model.update(**data)
        if flag < 0:
            self._cold[stage] = True
            return None, f"not solved: DAQP refused the problem (exit flag {flag})", 0
        x, _, flag, info = model.solve()
        iterations = int(info["iterations"])
        if flag < 0 or x is None or not math.isfinite(np.sum(x)):
            self._cold[stage] = True
            return None, EXIT_STATUS.get(flag, f"DAQP exit flag {flag}"), iterations
        # An empty working set is a cold start (and the next step then tries the
        # unconstrained optimum first).
        self._cold[stage] = not np.any(np.asarray(info["lam"]) != 0.0)
        return np.array(x), flag, iterations

    def _failed(self, status: str, iterations: int, t0: float) -> tuple[None, None, tuple]:
        self._cold = [True, True]
        return None, None, (status, iterations, time.perf_counter() - t0, math.nan, False,
                            math.nan)


__all__ = ["CondensedLtvQp"]
