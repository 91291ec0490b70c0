"""DAQP behind the MPC: the sparse QP condensed once onto the moves, solved by an active set.

The states of :class:`~quad_mpc.mpc.qp.MpcQp` are an affine function of the moves and of the
dynamics right-hand side, ``X = G V + R0 rhs_0 + Rw w``, so the QP in ``z = [X; V; s]`` has the
same solution as a dense QP in the 4 M moves alone::

    min 1/2 V^T H V + f^T V   s.t.  box on V,  motor rows on V,  soft rows lo <= S V + c <= hi

H, G, S and every map from the per-step data to f and to the soft rows' bounds are built once,
so a step is a few small matrix-vector products, DAQP's ``update`` and its ``solve``. DAQP
(a dual active-set method) keeps its factorization and the last step's working set, so a step
whose active set did not change costs one back-substitution. The soft state limits are DAQP
soft constraints with the QP's linear (exact L1) penalty per unit of violation, and a tiny
quadratic one that DAQP needs (see :data:`SOFT_QUADRATIC`); the slacks of the sparse QP are
read back as each soft row's violation.

Before calling DAQP a step tries the unconstrained optimum ``V = -H^-1 f`` (one precomputed
map from the QP vectors): when it meets every bound and soft row it is the solution (the QP is
strictly convex), and DAQP is not called. That is the usual step while tracking, and it saves
DAQP's ``update`` (which transforms f and every bound into its LDP form) and ``solve``: measured
30 us and 20 us through daqp's Python interface at load average 4 on the 2-core development
machine, against a 0.1 ms budget for the whole step. The working set DAQP starts from on the
next constrained step is then the empty one, which was this step's.

Same interface as :class:`~quad_mpc.mpc.solver.QpSolver`, so the controller, its fallback
ladder and its status reporting are the same for both backends.

The step from the controller's own data (:meth:`DaqpSolver.solve_step`): the QP vectors, the
steady-state targets and the condensed cost are all linear in the step's data
``theta = [dx_0, w, du_prev, r_dev, vel_ref, acc_ref]`` (328 numbers for N = M = 30), so the
maps from theta to the unconstrained moves and the constrained rows, to DAQP's f and to the
cost's constant are built once, by applying :meth:`MpcQp.set_step` and
:meth:`~quad_mpc.mpc.targets.Targets.steady` to the unit vectors of theta (exact: both are
linear). A step is then one matrix-vector product for the moves and every constrained value,
one for the states and one for the cost, instead of building q, l and u (measured in
docs/controller.md section 6). Data that might be beyond OSQP's range takes the step above
(q, l, u built and checked exactly), so both backends still fail on the same steps.
"""

from __future__ import annotations

import math
import time
from typing import Any

import daqp
import numpy as np
import scipy.linalg

from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.errors import SolverError
from quad_mpc.mpc.qp import MpcQp
from quad_mpc.mpc.solver import OSQP_DATA_LIMIT, QpSolution
from quad_mpc.mpc.targets import Targets
from quad_sim.errors import ConfigError
from quad_sim.state import NU

#: Largest prediction horizon the dense backend condenses: its state map G has 48 N M
#: entries (N = M = 200: 15 MB; the sparse OSQP backend goes to MAX_HORIZON).
MAX_DENSE_HORIZON = 200
#: Reciprocal quadratic weight (DAQP's ``rho``) on each soft row's violation: DAQP's soft
#: constraints add ``v^2 / (2 rho)`` to the linear penalty. Large, so that the penalty is the
#: sparse QP's exact L1 one to within ``v / rho`` per unit of violation.
SOFT_QUADRATIC = 1e6
#: DAQP's bound for "no bound" (it treats |b| >= 1e30 as infinite, like OSQP).
DAQP_INF = 1e30
#: DAQP exit flags (daqp/include/constants.h) -> status strings.
EXIT_STATUS = {1: "solved", 2: "solved (soft limits violated)", -1: "primal infeasible",
               -2: "cycling", -3: "unbounded", -4: "maximum iterations reached",
               -5: "nonconvex", -6: "overdetermined initial working set",
               -7: "run time limit reached"}
#: Sense flags of DAQP's constraints.
_SOFT = 8


class DaqpSolver:
    """DAQP on the condensed form of an :class:`MpcQp`.

    Parameters
    ----------
    qp : MpcQp
    config : MpcConfig
        Supplies ``max_iter`` (DAQP's iteration limit) and ``time_limit``. The OSQP tolerances
        do not apply: an active-set solution is exact to rounding.
    targets : Targets, optional
        The controller's targets; with them :meth:`solve_step` solves a step from the
        controller's data directly (the maps are built here).

    Raises
    ------
    ConfigError
        A horizon beyond :data:`MAX_DENSE_HORIZON`.
    SolverError
        DAQP refused the problem (e.g. a Hessian that is not positive definite).
    """

    def __init__(self, qp: MpcQp, config: MpcConfig, targets: Targets | None = None) -> None:
        n, N = qp._n, qp._N
        if N > MAX_DENSE_HORIZON:
            raise ConfigError(f"mpc.solver 'daqp' condenses the QP densely and takes N <= "
                              f"{MAX_DENSE_HORIZON}, got N = {N}; use 'osqp' for longer "
                              "horizons")
        self.qp, self.config = qp, config
        nxv, nuv = qp._nxv, qp._nuv
        self._n, self._nxv, self._nuv, self._nxu = n, nxv, nuv, nxv + nuv
        # ---- states as a function of the moves and of the dynamics right-hand side
        a = qp.A.tocsr()
        a_xx = a[:nxv, :nxv].toarray()      # block lower bidiagonal, unit diagonal
        a_xu = a[:nxv, nxv:nxv + nuv].toarray()
        inv_rhs = scipy.linalg.solve_triangular(a_xx, np.eye(nxv), lower=True,
                                                unit_diagonal=True)
        g = -inv_rhs @ a_xu                                     # (nxv, nuv)
        # The right-hand side is Ad dx_0 + w in block 0 and w in every later block.
        r0 = np.ascontiguousarray(inv_rhs[:, :n])
        rw = inv_rhs[:, n:].reshape(nxv, N - 1, n).sum(axis=1) if N > 1 else np.zeros((nxv, n))
        self._g = np.ascontiguousarray(g)
        # ---- cost: z_xu = T V + [t_x; 0] with T = [G; I]
        p = qp.P.toarray()[:self._nxu, :self._nxu]
        p = p + np.triu(p, 1).T                                 # full symmetric P
        t = np.vstack([g, np.eye(nuv)])
        pt = p @ t
        hessian = t.T @ pt
        self._hessian = 0.5 * (hessian + hessian.T)
        self._t_q = np.ascontiguousarray(t.T)                   # f = T^T q_xu + ...
        k = pt[:nxv].T                                          # ... + T^T P [t_x; 0]
        self._k_rhs = np.ascontiguousarray(np.hstack([k @ r0, k @ rw]))   # on [rhs_0; w]
        self._r_data = np.ascontiguousarray(np.hstack([r0, rw]))          # t_x = R data
        # Unconstrained optimum V = -H^-1 f straight from q_xu and the data.
        h_inv = np.linalg.inv(self._hessian)
        self._unc_q = np.ascontiguousarray(-h_inv @ self._t_q)
        self._unc_data = np.ascontiguousarray(-h_inv @ self._k_rhs)
        # The cost's term in t_x alone: 1/2 t_x^T P_xx t_x = 1/2 data^T (R^T P_xx R) data.
        p_xx = p[:nxv, :nxv]
        self._cost_data = self._r_data.T @ p_xx @ self._r_data
        # ---- constraints: the box on V is DAQP's simple bounds, then motor rows, soft rows
        box = slice(nxv, nxv + nuv)
        rows_a, lo, hi, sense = [], [qp.l[box]], [qp.u[box]], [np.zeros(nuv, dtype=np.intc)]
        self._n_motor = qp.n_motor
        if qp.n_motor:
            motor = slice(nxv + nuv, nxv + nuv + qp.n_motor)
            rows_a.append(a[motor, nxv:nxv + nuv].toarray())
            lo.append(qp.l[motor])
            hi.append(qp.u[motor])
            sense.append(np.zeros(qp.n_motor, dtype=np.intc))
        # One soft row per (limit, step): both sides of a limit share it, as they share a
        # slack in the sparse QP (only one side can be violated).
        n_soft = qp.ns
        self._n_soft = n_soft
        state_rows = np.zeros(n_soft, dtype=int)
        self._soft_lo: list[tuple[slice, slice]] = []     # (soft rows, rows of qp.l)
        self._soft_hi: list[tuple[slice, slice]] = []     # (soft rows, rows of qp.u)
        for k_lim, j, lower, rs in qp.soft_blocks:
            mine = slice(k_lim * N, (k_lim + 1) * N)
            state_rows[mine] = np.arange(N) * n + j
            (self._soft_lo if lower else self._soft_hi).append((mine, rs))
        if n_soft:
            rows_a.append(g[state_rows])
            lo.append(np.full(n_soft, -DAQP_INF))
            hi.append(np.full(n_soft, DAQP_INF))
            sense.append(np.full(n_soft, _SOFT, dtype=np.intc))
        self._state_rows = state_rows
        self._a = np.vstack(rows_a) if rows_a else np.zeros((0, nuv))

        self._lo = np.concatenate(lo)
        self._hi = np.concatenate(hi)
        self._sense = np.concatenate(sense)
        self._a_motor = self._a[:qp.n_motor]
        self._box_lo, self._box_hi = self._lo[:nuv].copy(), self._hi[:nuv].copy()
        self._motor_lo = self._lo[nuv:nuv + qp.n_motor].copy()
        self._motor_hi = self._hi[nuv:nuv + qp.n_motor].copy()
        self._soft_slice = slice(len(self._lo) - n_soft, len(self._lo))
        self._soft_lim_lo = np.full(n_soft, -DAQP_INF)
        self._soft_lim_hi = np.full(n_soft, DAQP_INF)
        self._f = np.zeros(nuv)
        self._data = np.zeros(2 * n)
        self._daqp = daqp.Model()
        self._daqp.settings = {"iter_limit": config.max_iter, "time_limit": config.time_limit}
        flag, _ = self._daqp.setup(self._hessian, self._f, self._a, self._hi.copy(),
                                   self._lo.copy(), self._sense.copy())
        if flag < 0:
            raise SolverError(f"DAQP setup failed (exit flag {flag}): is the condensed "
                              "Hessian positive definite?")
        if n_soft:
            m = len(self._lo)
            rho = np.full(m, SOFT_QUADRATIC)
            w = np.zeros(m)
            w[self._soft_slice] = config.soft_penalty
            self._daqp.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
        self._p_xx = p_xx
        if targets is not None:
            self._build_step_maps(targets)
        self.reset()

    def _build_step_maps(self, targets: Targets) -> None:
        """The maps of :meth:`solve_step`, from set_step and steady on theta's unit vectors."""
        qp, n, nuv, nxv, nxu = self.qp, self._n, self._nuv, self._nxv, self._nxu
        N, ny = qp._N, len(qp.model.tracked)
        sizes = {"dx0": n, "w": n, "du_prev": NU, "r_dev": N * ny, "vel": 3 * N, "acc": 3 * N}
        n_theta = sum(sizes.values())
        # buffer = [V | theta]: the states are one product with its first nuv + 2n entries.
        self._buf = np.zeros(nuv + n_theta)
        self._theta = self._buf[nuv:]
        parts, at = {}, 0
        for name, size in sizes.items():
            parts[name] = self._theta[at:at + size]
            at += size
        self._th_dx0, self._th_w, self._th_du = parts["dx0"], parts["w"], parts["du_prev"]
        self.r_out = parts["r_dev"].reshape(N, ny)      # Targets.preview writes r_dev here
        self._th_vel, self._th_acc = parts["vel"].reshape(N, 3), parts["acc"].reshape(N, 3)
        q_map = np.empty((nxu, n_theta))          # q_xu
        rhs_map = np.empty((nxv, n_theta))        # l of the dynamics rows
        u_ref_map = np.empty((N * NU, n_theta))
        xi_map = np.empty((n + NU, n_theta))
        probe = np.zeros(n_theta)
        views = [probe[a:a + b] for a, b in zip(np.cumsum([0, *sizes.values()])[:-1],
                                                 sizes.values())]
        dx0, w, du_prev = views[0], views[1], views[2]
        r_dev, vel, acc = views[3].reshape(N, ny), views[4].reshape(N, 3), views[5].reshape(N, 3)
        origin = np.array(qp.model.x_op)
        l_saved, u_saved, q_saved = qp.l.copy(), qp.u.copy(), qp.q.copy()
        for j in range(n_theta):
            probe[:] = 0.0
            probe[j] = 1.0
            tg = targets.steady(r_dev, vel, acc, w)
            qp.set_step(r_dev, vel, tg, dx0, du_prev, w, origin)
            q_map[:, j] = qp.q[:nxu]
            rhs_map[:, j] = qp.l[:nxv]
            u_ref_map[:, j] = qp.input_centres(tg).ravel()
            xi_map[:, j] = tg.xi_end
        qp.l[:], qp.u[:], qp.q[:] = l_saved, u_saved, q_saved
        data_map = np.vstack([rhs_map[:n], rhs_map[n:2 * n] if N > 1 else np.zeros((n, n_theta))])
        # Data surely below OSQP's range (|theta| below this bound: |q|, |l| < half the limit).
        rows = np.abs(np.vstack([q_map, rhs_map])).sum(axis=1).max()
        self._theta_limit = 0.5 * OSQP_DATA_LIMIT / max(1.0, float(rows))
        # Moves, DAQP's f and the states with no move.
        f_map = self._t_q @ q_map + self._k_rhs @ data_map
        unc_map = self._unc_q @ q_map + self._unc_data @ data_map
        tx_map = self._r_data @ data_map                 # only dx0 and w enter
        self._x_map = np.ascontiguousarray(np.hstack([self._g, tx_map[:, :2 * n]]))
        self._f_map = np.ascontiguousarray(f_map)
        self._tx_soft = np.ascontiguousarray(tx_map[self._state_rows, :2 * n])
        # Every value the unconstrained moves must keep within bounds: the moves (box), the
        # motor rows and the soft-limited states, as one map from theta.
        check = [unc_map]
        if self._n_motor:
            check.append(self._a_motor @ unc_map)
        if self._n_soft:
            check.append(self._g[self._state_rows] @ unc_map + tx_map[self._state_rows])
        self._check_map = np.ascontiguousarray(np.vstack(check))
        self._check = np.empty(self._check_map.shape[0])
        self._check_lo = np.concatenate([self._box_lo, self._motor_lo, self._soft_lim_lo])
        self._check_hi = np.concatenate([self._box_hi, self._motor_hi, self._soft_lim_hi])
        at = nuv + self._n_motor
        self._soft_lim_lo = self._check_lo[at:]          # the same numbers, one array
        self._soft_lim_hi = self._check_hi[at:]
        for mine, rows in self._soft_lo:
            self._soft_lim_lo[mine] = qp.l[rows]
        for mine, rows in self._soft_hi:
            self._soft_lim_hi[mine] = qp.u[rows]
        # Soft limits on x, y, z move with the origin (bound - origin_j), as in set_step.
        self._origin_soft = []
        for rows, lower, j, bound in qp._position_soft_rows:
            for mine, qrows in (self._soft_lo if lower else self._soft_hi):
                if qrows == rows:
                    self._origin_soft.append((mine, lower, j, bound))
        # The cost's constant: J = 1/2 V^T H V + f^T V + 1/2 theta^T C theta + rho sum(s),
        # C from set_step's constant (weighted squares of r_dev, du_prev, vel, u_ref, xi_end)
        # and the terms of the states with no move (1/2 t_x^T P_xx t_x + q_x^T t_x).
        off = {k: v for k, v in zip(sizes, np.cumsum([0, *sizes.values()])[:-1])}
        c = np.zeros((n_theta, n_theta))

        def diag(name: str, weights: np.ndarray) -> None:
            i = slice(off[name], off[name] + sizes[name])
            c[i, i] += np.diag(np.tile(weights, sizes[name] // len(weights)))

        diag("r_dev", qp._wy2)
        diag("du_prev", qp._wdu2)
        if qp._use_wv:
            diag("vel", qp._wv2)
        if qp._use_wu:
            c += u_ref_map.T @ (np.tile(qp._wu2, N)[:, None] * u_ref_map)
        if qp.config.terminal_cost:
            c += xi_map.T @ qp._p_term @ xi_map
        q_x = q_map[:nxv]
        cost = 2.0 * c + tx_map.T @ self._p_xx @ tx_map + q_x.T @ tx_map + tx_map.T @ q_x
        self._cost_map = np.ascontiguousarray(0.5 * (cost + cost.T))
        # theta^T C theta by its structure (measured 3.8 % dense for N = M = 30): the state
        # part s = [dx0, w, du_prev] couples to everything, the reference part rho to itself
        # almost only on the diagonal, the rest on a few entries (the last step's reference,
        # through the terminal target). theta^T C theta = s . (Css s + 2 Csr rho)
        # + sum(d rho^2) + rho_R^T E rho_R.
        k = 2 * n + NU
        c_full = self._cost_map
        rho = c_full[k:, k:]
        d = np.diag(rho).copy()
        off = rho - np.diag(d)
        coupled = np.flatnonzero(np.abs(off).max(axis=1) > 0.0)
        self._cost_split = None
        if len(coupled) <= 64:
            self._cost_split = (k, np.ascontiguousarray(np.hstack(
                [c_full[:k, :k], 2.0 * c_full[:k, k:]])), d, coupled,
                np.ascontiguousarray(off[np.ix_(coupled, coupled)]))

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the last solution and start from an empty working set."""
        self.forget()
        self.cold_start()

    def forget(self) -> None:
        """Forget the last solution (DAQP's working set is kept: it is frame-free)."""
        self._z: np.ndarray | None = None

    @property
    def solution(self) -> np.ndarray | None:
        """The last good primal solution z of the sparse QP (None after :meth:`forget`)."""
        return self._z

    def cold_start(self) -> None:
        """Start the next solve from an empty working set."""
        self._cold = True

    def update_settings(self, **settings: Any) -> None:
        """Change ``max_iter`` or ``time_limit`` at run time (other OSQP settings do not
        apply to DAQP and are refused).

        Raises
        ------
        ConfigError
            Another setting, or a time limit not below Ts.
        """
        mapped = {}
        for name, value in settings.items():
            if name == "time_limit":
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(f"time_limit must be a number [s], got {value!r}") from None
                if not 0.0 < value < self.config.Ts:
                    raise ConfigError(f"time_limit must be in (0, Ts = {self.config.Ts}) s")
                mapped["time_limit"] = float(value)
            elif name == "max_iter":
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ConfigError(f"max_iter must be an integer >= 1, got {value!r}")
                mapped["iter_limit"] = int(value)
            else:
                raise ConfigError(f"bad DAQP setting {name!r}: the dense backend takes "
                                  "max_iter and time_limit")
        self._daqp.settings = mapped

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only (on) or also by ``config.time_limit``."""
        self._daqp.settings = {"time_limit": 0.0 if on else self.config.time_limit}

    # ------------------------------------------------------------------ per step
    def load(self) -> bool:
        """Take the QP's current q, l, u; False (nothing taken) if they are beyond
        :data:`~quad_mpc.mpc.solver.OSQP_DATA_LIMIT` (the same limit as OSQP, so that both
        backends fail on the same steps)."""
        qp = self.qp
        if not qp.data_below(OSQP_DATA_LIMIT):
            return False
        n = self._n
        data = self._data
        data[:n] = qp.l[:n]                                # Ad dx_0 + w
        data[n:] = qp.l[n:2 * n] if qp._N > 1 else 0.0     # w
        self._t_x = self._r_data @ data                    # states with V = 0
        if self._n_soft:
            lim_lo, lim_hi = self._soft_lim_lo, self._soft_lim_hi
            for mine, rows in self._soft_lo:
                lim_lo[mine] = qp.l[rows]
            for mine, rows in self._soft_hi:
                lim_hi[mine] = qp.u[rows]
        return True

    def warm_start_shifted(self, origin: np.ndarray) -> bool:
        """Always True: DAQP starts from the last step's working set by itself (or from the
        empty one), so the controller need not roll the LQR out for a primal guess."""
        return True

    def warm_start(self, z: np.ndarray) -> None:
        """A primal guess means nothing to an active-set method: keep the working set."""

    def solve(self, origin: np.ndarray) -> QpSolution:
        """Solve the loaded QP; remember a good solution for the next step's status."""
        t0 = time.perf_counter()
        qp, nxv, nxu = self.qp, self._nxv, self._nxu
        q_xu = qp.q[:nxu]
        z = np.empty(qp.nz)
        v = z[nxv:nxu]
        np.matmul(self._unc_q, q_xu, out=v)
        v += self._unc_data @ self._data
        iterations, flag = 0, 1
        if not self._feasible(z):
            f = self._t_q @ q_xu
            f += self._k_rhs @ self._data
            if not math.isfinite(f.sum()):
                return self._failed("not solved: non-finite condensed cost", 0, t0)
            if self._n_soft:
                self._lo[self._soft_slice] = self._soft_lim_lo - self._t_x[self._state_rows]
                self._hi[self._soft_slice] = self._soft_lim_hi - self._t_x[self._state_rows]
            failed, flag, iterations = self._daqp_solve(f, v, t0)
            if failed is not None:
                return failed
            self._states(z)
        else:
            self._cold = True     # this step's working set is the empty one
        if self._n_soft:
            x = z[:nxv][self._state_rows]
            s = z[nxu:]
            np.maximum(self._soft_lim_lo - x, x - self._soft_lim_hi, out=s)
            np.maximum(s, 0.0, out=s)
        self._z = z
        # J = 1/2 z_xu^T P z_xu + q^T z with z_xu = T V + [t_x; 0], t_x = R data:
        # 1/2 V^T H V + (K data)^T V + 1/2 data^T R^T P_xx R data + q^T z (no f needed).
        data = self._data
        objective = float(0.5 * (v @ (self._hessian @ v)) + (self._k_rhs @ data) @ v
                          + 0.5 * (data @ self._cost_data @ data) + qp.q @ z)
        return QpSolution(z=z, accurate=True, status=EXIT_STATUS[flag], iterations=iterations,
                          run_time=time.perf_counter() - t0, objective=objective)

    def solve_step(self, dx0: np.ndarray, w: np.ndarray, du_prev: np.ndarray,
                   r_dev: np.ndarray, vel: np.ndarray, acc: np.ndarray, origin: np.ndarray
                   ) -> QpSolution | None:
        """Solve the step for this data (deviations, shapes (12,), (12,), (4,), (N, ny),
        (N, 3), (N, 3)) without building q, l, u; remember a good solution.

        Returns None, having solved nothing, for data that might be beyond OSQP's range: the
        caller then takes :meth:`MpcQp.set_step`, :meth:`load` and :meth:`solve`, whose exact
        check decides (so both backends fail on the same steps). ``origin`` (12,) moves the
        soft limits on x, y, z.
        """
        t0 = time.perf_counter()
        theta = self._theta
        self._th_dx0[:] = dx0
        self._th_w[:] = w
        self._th_du[:] = du_prev
        if r_dev is not self.r_out:
            self.r_out[:] = r_dev
        self._th_vel[:] = vel
        self._th_acc[:] = acc
        limit = self._theta_limit
        if not (theta.max() < limit and theta.min() > -limit):
            return None
        for mine, lower, j, bound in self._origin_soft:
            (self._soft_lim_lo if lower else self._soft_lim_hi)[mine] = bound - origin[j]
        nxv, nuv, nxu = self._nxv, self._nuv, self._nxu
        buf, check = self._buf, self._check
        v = buf[:nuv]
        np.matmul(self._check_map, theta, out=check)      # unconstrained moves + rows
        v[:] = check[:nuv]
        z = np.empty(self.qp.nz)
        x = z[:nxv]
        iterations, flag = 0, 1
        if (check >= self._check_lo).all() and (check <= self._check_hi).all():
            # The unconstrained optimum meets every constraint: it is the solution, and
            # f = -H V there, so J = -1/2 V^T H V + the constant.
            self._cold = True     # this step's working set is the empty one
            cost = -0.5 * float(v @ (self._hessian @ v))
        else:
            f = self._f_map @ theta
            if self._n_soft:
                tx = self._tx_soft @ buf[nuv:nuv + 2 * self._n]
                np.subtract(self._soft_lim_lo, tx, out=self._lo[self._soft_slice])
                np.subtract(self._soft_lim_hi, tx, out=self._hi[self._soft_slice])
            failed, flag, iterations = self._daqp_solve(f, v, t0)
            if failed is not None:
                return failed
            cost = float(0.5 * (v @ (self._hessian @ v)) + f @ v)
        np.matmul(self._x_map, buf[:nuv + 2 * self._n], out=x)
        z[nxv:nxu] = v
        if self._n_soft and iterations == 0:
            z[nxu:] = 0.0              # every soft limit met (checked above): no slack
        elif self._n_soft:
            xs = x[self._state_rows]
            s = z[nxu:]
            np.maximum(self._soft_lim_lo - xs, xs - self._soft_lim_hi, out=s)
            np.maximum(s, 0.0, out=s)
            cost += self.config.soft_penalty * float(s.sum())
        cost += 0.5 * self._theta_cost(theta)
        self._z = z
        return QpSolution(z=z, accurate=True, status=EXIT_STATUS[flag], iterations=iterations,
                          run_time=time.perf_counter() - t0, objective=cost)

    def _theta_cost(self, theta: np.ndarray) -> float:
        """theta^T C theta, C the cost's constant (see _build_step_maps)."""
        if self._cost_split is None:
            return float(theta @ (self._cost_map @ theta))
        k, head, d, coupled, off = self._cost_split
        s, rho = theta[:k], theta[k:]
        rc = rho[coupled]
        return float(s @ (head @ theta) + d @ (rho * rho) + rc @ (off @ rc))

    def _states(self, z: np.ndarray) -> None:
        """z[:nxv] = the states for the moves in z (G V + t_x)."""
        x = z[:self._nxv]
        np.matmul(self._g, z[self._nxv:self._nxu], out=x)
        x += self._t_x

    def _feasible(self, z: np.ndarray) -> bool:
        """Fill the states of z from its moves; True if z meets every constraint (box,
        motor rows, soft rows: then it is the optimum, since no constraint is active)."""
        v = z[self._nxv:self._nxu]
        if not ((v >= self._box_lo).all() and (v <= self._box_hi).all()):
            return False
        if self._n_motor:
            m = self._a_motor @ v
            if not ((m >= self._motor_lo).all() and (m <= self._motor_hi).all()):
                return False
        self._states(z)
        if self._n_soft:
            x = z[:self._nxv][self._state_rows]
            if not ((x >= self._soft_lim_lo).all() and (x <= self._soft_lim_hi).all()):
                return False
        return bool(math.isfinite(v.sum()))

    def _daqp_solve(self, f: np.ndarray, v: np.ndarray, t0: float
                    ) -> tuple[QpSolution | None, int, int]:
        """Hand DAQP this step's linear term and bounds (its working set warm unless cold) and
        solve into ``v``; returns (the failure, or None; DAQP's exit flag; iterations)."""
        if self._cold:
            flag = self._daqp.update(f=f, bupper=self._hi, blower=self._lo, sense=self._sense)
        else:
            flag = self._daqp.update(f=f, bupper=self._hi, blower=self._lo)
        if flag < 0:        # DAQP kept the previous data: do not solve that again
            return self._failed(f"not solved: DAQP refused the update (exit flag {flag})",
                                0, t0), flag, 0
        v_daqp, _, flag, info = self._daqp.solve()
        iterations = int(info["iterations"])
        if flag < 0 or v_daqp is None or not math.isfinite(v_daqp.sum()):
            status = EXIT_STATUS.get(flag, f"DAQP exit flag {flag}")
            return self._failed(status, iterations, t0), flag, iterations
        self._cold = False
        v[:] = v_daqp
        return None, flag, iterations

    def _failed(self, status: str, iterations: int, t0: float) -> QpSolution:
        self._cold = True                   # do not let a failed working set seed the next
        return QpSolution(z=None, accurate=False, status=status, iterations=iterations,
                          run_time=time.perf_counter() - t0)


__all__ = ["DAQP_INF", "DaqpSolver", "EXIT_STATUS", "MAX_DENSE_HORIZON", "SOFT_QUADRATIC"]
