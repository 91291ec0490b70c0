"""The LTV MPC's QP condensed onto the moves each step and solved by DAQP (``mpc.solver: daqp``).

The sparse LTV QP (:mod:`quad_mpc.mpc.ltv`) changes its dynamics blocks every step, so OSQP
refactors its KKT matrix and then iterates (measured 0.8 ms p50 per solve on the development
machine, above the 2 ms step budget at p99). Here the states are eliminated instead::

    X = G V + h,   G[i, j] = Ad_i .. Ad_{j+1} Bd_j (j <= i),   h_i = Ad_i h_{i-1} + c_i

which leaves a dense QP in the 4 N moves V alone::

    min 1/2 V^T H V + f^T V   s.t.  box on V,  motor rows on V,  soft rows lo <= S V + s_h <= hi
    H = 2 (Gs^T Gs + Gt^T P_T Gt) + H_u,   Gs = (I (x) L_Q) G,  Gt = [G_N; E_{N-1}]

with ``Q = L_Q^T L_Q`` (the stage weight has 7 non-zero entries, so Gs has 7 rows per step),
``H_u`` the constant input and move weights, and the soft rows the rows of G of the limited
states. Each step first tries the unconstrained optimum (one Cholesky solve); only when it
breaks a bound, a motor row or a soft limit is DAQP called, with the new H and rows and the
previous step's working set. The soft limits are DAQP soft constraints with the linear penalty
of the sparse QP and the tiny quadratic one of :mod:`quad_mpc.mpc.dense`.
"""

from __future__ import annotations

import math
import time
from typing import Any

import daqp
import numpy as np
import scipy.linalg

from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.dense import DAQP_INF, EXIT_STATUS, SOFT_QUADRATIC
from quad_sim.errors import ConfigError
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

    Raises
    ------
    ConfigError
        A move weight and an input weight both zero for some input (the condensed Hessian
        would be singular in that input's moves).
    """

    def __init__(self, config: MpcConfig, q_state: np.ndarray, wu2: np.ndarray,
                 wdu2: np.ndarray, soft: list[tuple[int, float, float]],
                 motor_matrix: np.ndarray, u_lb: np.ndarray, u_ub: np.ndarray) -> None:
        N, n, m = config.N, NX, NU
        if np.any((wu2 <= 0.0) & (wdu2 <= 0.0)):
            raise ConfigError("mpc.model 'ltv' with mpc.solver 'daqp' needs input_weights or "
                              "input_rate_weights > 0 for every input (the condensed Hessian "
                              "must be positive definite); use mpc.solver 'osqp' otherwise")
        self.config = config
        self._N, self._nv = N, N * m
        lam, vec = np.linalg.eigh(q_state)
        keep = lam > 1e-12 * max(lam.max(), 1.0)
        self._lq = np.sqrt(lam[keep])[:, None] * vec[:, keep].T      # (k, 12), Q = Lq^T Lq
        self._wu2, self._wdu2 = wu2, wdu2
        hu = np.zeros((N, m, N, m))
        for j in range(N):
            hu[j, :, j, :] = np.diag(wu2 + wdu2 * (2.0 if j < N - 1 else 1.0))
            if j < N - 1:
                hu[j, :, j + 1, :] = hu[j + 1, :, j, :] = -np.diag(wdu2)
        self._h_u = 2.0 * hu.reshape(self._nv, self._nv)
        self._g = np.zeros((N * n, self._nv))
        self._h = np.zeros((N, n))
        # Constraints: the box is DAQP's simple bounds, then the motor rows, then soft rows.
        self._box_lo, self._box_hi = np.tile(u_lb, N), np.tile(u_ub, N)
        self._motor = (scipy.linalg.block_diag(*[motor_matrix] * N)
                       if config.motor_constraints else np.zeros((0, self._nv)))
        rows = [(i * n + j, lo, hi) for j, lo, hi in soft for i in range(N)]
        self._soft_rows = np.array([r for r, _, _ in rows], dtype=int)
        self._soft_state = np.array([r % n for r, _, _ in rows], dtype=int)
        self._soft_lo = np.array([lo for _, lo, _ in rows], dtype=float)
        self._soft_hi = np.array([hi for _, _, hi in rows], dtype=float)
        n_motor, n_soft = self._motor.shape[0], len(rows)
        self._n_motor, self._n_soft = n_motor, n_soft
        self._a = np.zeros((n_motor + n_soft, self._nv))
        self._a[:n_motor] = self._motor
        nb = self._nv + n_motor + n_soft
        self._lo, self._hi = np.full(nb, -DAQP_INF), np.full(nb, DAQP_INF)
        self._lo[:self._nv], self._hi[:self._nv] = self._box_lo, self._box_hi
        self._lo[self._nv:self._nv + n_motor] = 0.0
        self._hi[self._nv:self._nv + n_motor] = 1.0
        self._sense = np.zeros(nb, dtype=np.intc)
        self._sense[self._nv + n_motor:] = _SOFT
        self._soft_w = np.zeros(nb)
        self._soft_w[self._nv + n_motor:] = config.soft_penalty
        self._daqp: Any = None
        self._settings = {"iter_limit": config.max_iter, "time_limit": config.time_limit}
        self.cold_start()

    def cold_start(self) -> None:
        """Start the next DAQP solve from an empty working set."""
        self._cold = True

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only (on) or also by ``config.time_limit``."""
        self._settings["time_limit"] = 0.0 if on else self.config.time_limit
        if self._daqp is not None:
            self._daqp.settings = dict(self._settings)

    @property
    def size(self) -> tuple[int, int, int]:
        """(variables, constraints incl. simple bounds, entries of the constraint rows)."""
        return self._nv, len(self._lo), self._a.size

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
        g, h = self._g, self._h
        h[0] = ad[0] @ x0 + c[0]
        g[:n, :m] = bd[0]
        for i in range(1, N):
            r, p = slice(i * n, (i + 1) * n), slice((i - 1) * n, i * n)
            g[r, :i * m] = ad[i] @ g[p, :i * m]
            g[r, i * m:(i + 1) * m] = bd[i]
            h[i] = ad[i] @ h[i - 1] + c[i]
        lq = self._lq
        gs = np.matmul(lq, g.reshape(N, n, nv)).reshape(-1, nv)    # (N k, nv)
        rs = ((h - x_ref) @ lq.T).ravel()
        gt = np.zeros((n + m, nv))
        gt[:n] = g[-n:]
        gt[n:, -m:] = np.eye(m)
        xi0 = np.concatenate([h[-1], np.zeros(m)]) - xi_ref
        pg = p_term @ gt
        hess = 2.0 * (gs.T @ gs + gt.T @ pg)
        hess += self._h_u
        f = 2.0 * (gs.T @ rs + pg.T @ xi0)
        f -= 2.0 * (self._wu2 * u_ref).ravel()
        f[:m] -= 2.0 * self._wdu2 * u_prev
        const = float(rs @ rs + xi0 @ p_term @ xi0 + np.sum(self._wu2 * u_ref * u_ref)
                      + self._wdu2 @ (u_prev * u_prev))
        if not (math.isfinite(hess.sum()) and math.isfinite(f.sum())):
            return self._failed("not solved: non-finite condensed QP", 0, t0)
        soft_h = h.ravel()[self._soft_rows] if self._n_soft else None
        soft_lo = self._soft_lo - origin_shift[self._soft_state] if self._n_soft else None
        soft_hi = self._soft_hi - origin_shift[self._soft_state] if self._n_soft else None
        try:
            v = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(hess), f)
        except (np.linalg.LinAlgError, ValueError):
            return self._failed("not solved: condensed Hessian not positive definite", 0, t0)
        iterations, flag = 0, 1
        if not self._feasible(v, g, soft_h, soft_lo, soft_hi):
            a = self._a
            if self._n_soft:
                a[self._n_motor:] = g[self._soft_rows]
                k = nv + self._n_motor
                self._lo[k:] = np.maximum(soft_lo - soft_h, -DAQP_INF)
                self._hi[k:] = np.minimum(soft_hi - soft_h, DAQP_INF)
            flag = self._load(hess, f)
            if flag < 0:
                return self._failed(f"not solved: DAQP refused the problem (exit flag {flag})",
                                    0, t0)
            v_daqp, _, flag, info = self._daqp.solve()
            iterations = int(info["iterations"])
            status = EXIT_STATUS.get(flag, f"DAQP exit flag {flag}")
            if flag < 0 or v_daqp is None or not math.isfinite(np.sum(v_daqp)):
                return self._failed(status, iterations, t0)
            self._cold = False
            v = np.array(v_daqp)
        else:
            self._cold = True          # this step's working set is the empty one
        x = (g @ v).reshape(N, n) + h
        violation = 0.0
        cost = float(0.5 * v @ (hess @ v) + f @ v + const)
        if self._n_soft:
            xs = x.ravel()[self._soft_rows]
            s = np.maximum(np.maximum(soft_lo - xs, xs - soft_hi), 0.0)
            violation = float(s.max())
            cost += self.config.soft_penalty * float(s.sum())
        states = np.vstack([x0, x])
        return states, v.reshape(N, m), (EXIT_STATUS[flag], iterations,
                                         time.perf_counter() - t0, cost, True, violation)

    def _feasible(self, v: np.ndarray, g: np.ndarray, soft_h: Any, soft_lo: Any,
                  soft_hi: Any) -> bool:
        """Whether the unconstrained optimum ``v`` meets the box, motor rows and soft limits
        (it is then the solution: no constraint is active and the penalties are zero)."""
        if not ((v >= self._box_lo).all() and (v <= self._box_hi).all()):
            return False
        if self._n_motor:
            w = self._motor @ v
            if not ((w >= 0.0).all() and (w <= 1.0).all()):
                return False
        if self._n_soft:
            xs = g[self._soft_rows] @ v + soft_h
            if not ((xs >= soft_lo).all() and (xs <= soft_hi).all()):
                return False
        return bool(math.isfinite(v.sum()))

    def _load(self, hess: np.ndarray, f: np.ndarray) -> int:
        """Give DAQP this step's data (set it up on the first call); its exit flag."""
        if self._daqp is None:
            self._daqp = daqp.Model()
            self._daqp.settings = dict(self._settings)
            flag, _ = self._daqp.setup(hess, f, self._a, self._hi.copy(), self._lo.copy(),
                                       self._sense.copy())
            if flag >= 0 and self._n_soft:
                rho = np.full(len(self._lo), SOFT_QUADRATIC)
                self._daqp.soft_weights(rho_l=rho, rho_u=rho, w_l=self._soft_w,
                                        w_u=self._soft_w)
            if flag < 0:
                self._daqp = None
            return flag
        if self._cold:
            return self._daqp.update(H=hess, f=f, A=self._a, bupper=self._hi,
                                     blower=self._lo, sense=self._sense)
        return self._daqp.update(H=hess, f=f, A=self._a, bupper=self._hi, blower=self._lo)

    def _failed(self, status: str, iterations: int, t0: float) -> tuple[None, None, tuple]:
        self._cold = True
        return None, None, (status, iterations, time.perf_counter() - t0, math.nan, False,
                            math.nan)


__all__ = ["CondensedLtvQp"]
