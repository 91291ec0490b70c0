"""The sparse QP of the MPC (paper eqs. 19-37): matrices built once, vectors set per step.

Decision vector (deviations from the operating point of the :class:`LinearModel`, moved each
step to the current position -- exact, since the dynamics do not depend on position)::

    z = [ x_1 .. x_N  (12 N) | v_0 .. v_{M-1}  (4 M) | s  (n_limits N) ]

with the blocked input ``u_i = v_{min(i, M-1)}`` (control horizon M: the inputs after the M-th
move are held, as in the MATLAB MPC toolbox the paper used) and one slack per soft limit and
prediction step. The cost (weights are squared, MATLAB style, eq. 25)::

    J = sum_{i=1..N}   |Wy (C_track x_i - r_i)|^2 + |Wv (vel(x_i) - vel_ref_i)|^2
      + sum_{i=0..N-1} |Wu (u_i - u_ref_i)|^2 + sum_{i=0..M-1} |Wdu (v_i - v_{i-1})|^2
      + [xi_N - xi_ref]^T (P_inf - Q_xi) [xi_N - xi_ref]     (optional terminal cost)
      + rho * sum(s)                                         (exact L1 penalty, soft limits)

where ``r_i`` and ``vel_ref_i`` are the reference's tracked outputs and velocity at
``t_k + i Ts`` (the velocity term is beyond the paper; ``r_i`` is optionally pulled to within
``max_reference_distance`` of the vehicle), ``v_{-1}`` the previously applied input,
``u_ref_i`` the steady-state input for the disturbance estimate plus the thrust feed-forward of
the reference's acceleration, ``xi_ref = [x_ref; u_ref]`` the matching full-state target at
step N (steady state + reference velocity + feed-forward tilt), and ``P_inf`` the DARE solution
of the rate-augmented system ``xi = [x; u_prev]`` (so that with M = N the terminal cost makes
the unconstrained MPC the infinite-horizon LQR). Constraint rows::

    x_{i+1} - Ad x_i - Bd v_b(i) = (Ad x_0 if i == 0) + Ed d     dynamics (l = u)
    u_lb - u_op <= v_j <= u_ub - u_op                            eqs. 28-30
    0 <= Minv (u_op + v_j) / W^2 <= 1                            optional motor limits
    lo - s_ik <= x_i[j] ,  x_i[j] <= hi + s_ik ,  s_ik >= 0      soft limits, eqs. 31-37


Per step only q, l and u change (:meth:`MpcQp.set_step`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from quad_mpc.linearization import LinearModel, mixer_inverse_matrix
from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.cost import CostWeights
from quad_mpc.mpc.errors import SolverError
from quad_mpc.mpc.targets import StepTargets
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX, PSI, STATE_NAMES

_INF = math.inf


class MpcQp:
    """The QP ``min 1/2 z^T P z + q^T z  s.t.  l <= A z <= u`` of the MPC.

    Parameters
    ----------
    model : LinearModel
    config : MpcConfig
    params : VehicleParams
        Supplies the input bounds and the mixer for the motor constraints.
    weights : CostWeights
    terminal : ndarray, shape (16, 16)
        Terminal weight on ``xi_N - xi_ref`` (used when ``config.terminal_cost``).

    Attributes
    ----------
    P : scipy.sparse.csc_matrix, shape (nz, nz)
        Upper triangle of the cost Hessian (fixed).
    A : scipy.sparse.csc_matrix, shape (rows, nz)
        Constraint matrix (fixed).
    q, l, u : ndarray
        Linear cost and constraint bounds; :meth:`set_step` rewrites them in place.
    block : ndarray of int, shape (N,)
        Index of the blocked move each prediction step uses.
    """

    def __init__(self, model: LinearModel, config: MpcConfig, params: VehicleParams,
                 weights: CostWeights, terminal: np.ndarray) -> None:
        self.model, self.config, self.params = model, config, params
        n, m, N, M = NX, NU, config.N, config.M
        self._n, self._m, self._N, self._M = n, m, N, M
        u_lb, u_ub = params.input_bounds()
        self._wy2 = weights.wy2
        self._m2wy2 = -2.0 * weights.wy2
        self._wv2, self._wu2, self._wdu2 = weights.wv2, weights.wu2, weights.wdu2
        self._use_wv, self._use_wu = weights.use_velocity, weights.use_input
        self._q_state = weights.q_state
        self._p_term = terminal
        # Blocked input index of each prediction step and how often each move is used.
        self.block = np.minimum(np.arange(N), M - 1)
        self._count = np.bincount(self.block, minlength=M).astype(float)
        # (M, N) 0/1 matrix: which prediction steps use which blocked move.
        self._block_sum = np.zeros((M, N))
        self._block_sum[self.block, np.arange(N)] = 1.0
        tracked = list(model.tracked)
        self._tracked_idx = np.array(tracked, dtype=int)
        self._xyz_psi = tracked == [0, 1, 2, PSI]

        self._soft_idx = np.array([STATE_NAMES.index(nm) for nm, _, _ in config.soft_limits],
                                  dtype=int)
        self._soft_lo = np.array([lo for _, lo, _ in config.soft_limits])
        self._soft_hi = np.array([hi for _, _, hi in config.soft_limits])
        self._nlim = len(self._soft_idx)
        self.ns = self._nlim * N            # one slack per soft limit and prediction step
        nxv, nuv = n * N, m * M
        self.nz, self._nxv, self._nuv = nxv + nuv + self.ns, nxv, nuv

        self.P = self._hessian()
        self.A, self.l, self.u, n_motor, n_soft_blocks = self._constraints(u_lb, u_ub)
        self.n_motor = n_motor              # rows of the motor limits (after the input box)
        # Linear cost pieces that do not change: the slack penalty.
        self.q = np.zeros(self.nz)
        self.q[nxv + nuv:] = config.soft_penalty
        self._shift_z, self._shift_y = self._shift_maps(n_motor, n_soft_blocks)
        # Views and factors set_step uses every step (the same numbers as computed in place).
        self._qx = self.q[:nxv].reshape(N, n)
        self._qu = self.q[nxv:nxv + nuv].reshape(M, NU)
        self._rhs = self.l[:nxv].reshape(N, n)
        self._2wv2, self._m2wu2, self._2wdu2 = 2.0 * self._wv2, -2.0 * self._wu2, 2.0 * self._wdu2

    def _hessian(self) -> sp.csc_matrix:
        """Upper triangle of OSQP's P: J = z^T H z + g^T z + c  ->  P = 2 H, q = g."""
        n, m, N, M, ns, nz = self._n, self._m, self._N, self._M, self.ns, self.nz
        nxv, nuv, cfg = self._nxv, self._nuv, self.config
        qx = self._q_state
        h_x = sp.kron(sp.eye(N), qx, format="lil")
        t = self._p_term
        if cfg.terminal_cost:
            h_x[nxv - n:, nxv - n:] = qx + t[:n, :n]
        h_u = sp.lil_matrix((nuv, nuv))
        for j in range(M):
            blk = np.diag(self._count[j] * self._wu2 + self._wdu2 * (2.0 if j < M - 1 else 1.0))
            h_u[j * m:(j + 1) * m, j * m:(j + 1) * m] = blk
            if j < M - 1:
                h_u[j * m:(j + 1) * m, (j + 1) * m:(j + 2) * m] = -np.diag(self._wdu2)
                h_u[(j + 1) * m:(j + 2) * m, j * m:(j + 1) * m] = -np.diag(self._wdu2)
        if cfg.terminal_cost:
            h_u[nuv - m:, nuv - m:] = h_u[nuv - m:, nuv - m:].toarray() + t[n:, n:]
        h = sp.block_diag([h_x, h_u, sp.csc_matrix((ns, ns))], format="lil")
        if cfg.terminal_cost:
            h[nxv - n:nxv, nz - ns - m:nz - ns] = t[:n, n:]
            h[nz - ns - m:nz - ns, nxv - n:nxv] = t[n:, :n]
        return sp.triu(sp.csc_matrix(2.0 * h), format="csc")

    def _constraints(self, u_lb: np.ndarray, u_ub: np.ndarray
                     ) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray, int, int]:
        """A, l, u, the number of motor rows and the number of soft-limit row blocks."""
        n, N, M, ns = self._n, self._N, self._M, self.ns
        nxv, nuv, cfg, model = self._nxv, self._nuv, self.config, self.model
        ad, bd = model.Ad, model.Bd
        rows: list[sp.spmatrix] = []
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        # Dynamics: x_{i+1} - Ad x_i - Bd v_b(i) = rhs_i.
        a_xx = sp.eye(nxv) - sp.kron(sp.eye(N, k=-1), ad)
        sel = sp.csr_matrix((np.ones(N), (np.arange(N), self.block)), shape=(N, M))
        a_xu = -sp.kron(sel, bd)
        rows.append(sp.hstack([a_xx, a_xu, sp.csc_matrix((nxv, ns))]))
        lo.append(np.zeros(nxv))
        hi.append(np.zeros(nxv))
        # Input box bounds on every move (eqs. 28-30).
        rows.append(sp.hstack([sp.csc_matrix((nuv, nxv)), sp.eye(nuv), sp.csc_matrix((nuv, ns))]))
        lo.append(np.tile(u_lb - model.u_op, M))
        hi.append(np.tile(u_ub - model.u_op, M))
        n_motor = 0
        if cfg.motor_constraints:
            w2 = self.params.omega_max ** 2
            # Rows in fractions of omega_max^2. OSQP's termination test is absolute per row
            # (eps_abs + eps_rel * largest vector norm, ~1e-2 for a 100 m plan), so rotors
            # may exceed the limit by that much; the plant saturates them anyway. Rows in
            # percent would be 100x tighter but took about 10x the iterations in a trial.
            minv = mixer_inverse_matrix(self.params) / w2
            rows.append(sp.hstack([sp.csc_matrix((nuv, nxv)), sp.kron(sp.eye(M), minv),
                                   sp.csc_matrix((nuv, ns))]))
            base = minv @ model.u_op
            lo.append(np.tile(-base, M))
            hi.append(np.tile(1.0 - base, M))
            n_motor = nuv
        # Soft limits, one slack s_ik >= 0 per limit k and step i (slack index k N + i) and one
        # block of N rows per (limit, side):
        #   lower side  x_i[j] + s_ik >= lo_k,   upper side  x_i[j] - s_ik <= hi_k  (deviations).
        n_soft_blocks = 0
        row0 = sum(r.shape[0] for r in rows)
        # Limits on x, y, z depend on the moving origin (see set_step): (rows, state, bound).
        self._position_soft_rows: list[tuple[slice, bool, int, float]] = []
        # Every (limit k, state j, lower side?, rows) block, for the condensed form.
        self.soft_blocks: list[tuple[int, int, bool, slice]] = []
        for k, (j, l_k, u_k) in enumerate(zip(self._soft_idx, self._soft_lo, self._soft_hi)):
            for sign, bound in ((+1.0, l_k), (-1.0, u_k)):
                if math.isinf(bound):
                    continue
                sel_x = sp.csr_matrix((np.ones(N), (np.arange(N), np.arange(N) * n + j)),
                                      shape=(N, nxv))
                sel_s = sp.csr_matrix((np.full(N, sign), (np.arange(N), k * N + np.arange(N))),
                                      shape=(N, ns))
                rows.append(sp.hstack([sel_x, sp.csc_matrix((N, nuv)), sel_s]))
                b = bound - model.x_op[j]
                lo.append(np.full(N, b if sign > 0 else -_INF))
                hi.append(np.full(N, _INF if sign > 0 else b))
                rs = slice(row0 + n_soft_blocks * N, row0 + (n_soft_blocks + 1) * N)
                self.soft_blocks.append((k, int(j), sign > 0, rs))
                if j < 3:
                    self._position_soft_rows.append((rs, sign > 0, int(j), float(bound)))
                n_soft_blocks += 1
        if ns:
            rows.append(sp.hstack([sp.csc_matrix((ns, nxv + nuv)), sp.eye(ns)]))
            lo.append(np.zeros(ns))
            hi.append(np.full(ns, _INF))
        return (sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi),
                n_motor, n_soft_blocks)

    def _shift_maps(self, n_motor: int, n_soft_blocks: int) -> tuple[np.ndarray, np.ndarray]:
        """Shift permutations of z and of the duals for the warm start (block i <- block i+1,
        last block repeated)."""
        n, m, N, M, nxv, nuv = self._n, self._m, self._N, self._M, self._nxv, self._nuv
        xs = np.concatenate([np.arange(n) + n * min(i + 1, N - 1) for i in range(N)])
        us = np.concatenate([np.arange(m) + m * min(j + 1, M - 1) for j in range(M)])
        step = np.minimum(np.arange(N) + 1, N - 1)           # i <- i+1 within N-blocks
        ss = np.concatenate([k * N + step for k in range(self._nlim)] or [np.zeros(0, int)])
        shift_z = np.concatenate([xs, nxv + us, nxv + nuv + ss]).astype(int)
        ys = [xs, nxv + us]
        off = nxv + nuv
        if n_motor:
            ys.append(off + us)
            off += n_motor
        for blk in range(n_soft_blocks):
            ys.append(off + blk * N + step)
        off += n_soft_blocks * N
        ys.append(off + ss)
        shift_y = np.concatenate(ys).astype(int)
        if len(shift_y) != self.A.shape[0]:
            raise SolverError("internal error: dual shift map has the wrong size")
        return shift_z, shift_y

    # ------------------------------------------------------------------ per step
    def set_step(self, r_dev: np.ndarray, vel: np.ndarray, targets: StepTargets,
                 dx0: np.ndarray, du_prev: np.ndarray, w: np.ndarray,
                 origin: np.ndarray) -> float:
        """Write this step's q, l and u (in place) and return the cost's constant term.

        Parameters
        ----------
        r_dev : ndarray, shape (N, ny)
            Tracked outputs' references (deviations).
        vel : ndarray, shape (N, 3)
            Reference velocity [m/s].
        targets : StepTargets
        dx0 : ndarray, shape (12,)
            Current state (deviation).
        du_prev : ndarray, shape (4,)
            Previously applied input (deviation).
        w : ndarray, shape (12,)
            Disturbance term of the prediction model.
        origin : ndarray, shape (12,)
            Origin of the deviation coordinates (the operating point at the current position).

        Returns
        -------
        float
            c in ``J = z^T H z + q^T z + c``.
        """
        n, N, M, nxv = self._n, self._N, self._M, self._nxv
        # ---- linear cost: J = z^T H z + q^T z + const
        qx, qu = self._qx, self._qu
        qx[:] = 0.0
        if self._xyz_psi:
            np.multiply(r_dev[:, 0:3], self._m2wy2[0:3], out=qx[:, 0:3])
            np.multiply(r_dev[:, 3], self._m2wy2[3], out=qx[:, PSI])
        else:
            qx[:, self._tracked_idx] = self._m2wy2 * r_dev
        const = float(np.einsum("ij,j,ij->", r_dev, self._wy2, r_dev)
                      + self._wdu2 @ (du_prev * du_prev))
        if self._use_wv:
            qx[:, 3:6] -= self._2wv2 * vel
            const += float(np.einsum("ij,j,ij->", vel, self._wv2, vel))
        if self._use_wu:
            u_ref = self.input_centres(targets)
            # Moves used by several steps collect those steps' centres (identity when M == N).
            summed = u_ref if M == N else self._block_sum @ u_ref
            np.multiply(summed, self._m2wu2, out=qu)
            const += float(np.einsum("ij,j,ij->", u_ref, self._wu2, u_ref))
        else:
            qu[:] = 0.0
        qu[0] -= self._2wdu2 * du_prev
        if self.config.terminal_cost:
            xi_end = targets.xi_end
            g = -2.0 * (self._p_term @ xi_end)
            qx[-1] += g[:n]
            qu[-1] += g[n:]
            const += float(xi_end @ self._p_term @ xi_end)

        # ---- dynamics right-hand side (l = u): Ad x_0 + w, then w
        l, u = self.l, self.u
        rhs = self._rhs
        rhs[:] = w
        rhs[0] += self.model.Ad @ dx0
        u[:nxv] = l[:nxv]
        for rows, lower, j, bound in self._position_soft_rows:
            (l if lower else u)[rows] = bound - origin[j]
        return const

    def input_centres(self, targets: StepTargets) -> np.ndarray:
        """u_ref_i (N, 4), deviations: the steady input for step N plus the thrust
        feed-forward of each step's reference acceleration (what the input weight centres on).
        """
        u_ref = np.empty((self._N, NU))
        u_ref[:] = targets.steady_end[self._n:]
        u_ref[:, 0] += targets.ff[:, 2]
        return u_ref

    def data_below(self, limit: float) -> bool:
        """Every entry of the data :meth:`set_step` changes is below ``limit`` in magnitude
        (only q and the dynamics rows depend on the reference and the disturbance)."""
        return bool(np.abs(self.q).max() < limit and np.abs(self.l[:self._nxv]).max() < limit)

    def cold_duals(self) -> np.ndarray:
        """Dual start with no soft limit active: zero, except the multipliers of s >= 0 at
        -rho (ADMM would otherwise need hundreds of iterations to grow them from 0 to the
        large exact-penalty weight)."""
        y = np.zeros(self.A.shape[0])
        if self.ns:
            y[-self.ns:] = -self.config.soft_penalty
        return y

    def shifted(self, z: np.ndarray, y: np.ndarray, moved: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Previous solution (z, y) shifted one step, for the warm start.

        ``moved`` (3,) [m] is how far the origin moved since: the predicted positions are
        re-expressed about the new one.
        """
        z_ws = z[self._shift_z]
        z_ws[:self._nxv].reshape(self._N, self._n)[:, 0:3] -= moved
        return z_ws, y[self._shift_y]

    def primal(self, states: np.ndarray, inputs: np.ndarray, origin: np.ndarray
               ) -> np.ndarray:
        """z of an absolute plan (states (N+1, 12), inputs (N, 4)); slacks zero."""
        nxv, nuv = self._nxv, self._nuv
        z0 = np.zeros(self.nz)
        z0[:nxv] = (states[1:] - origin).ravel()
        z0[nxv:nxv + nuv] = (inputs[:self._M] - self.model.u_op).ravel()
        return z0

    def plan(self, z: np.ndarray, dx0: np.ndarray, origin: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        """The plan in a solution z: absolute states (N+1, 12) from ``dx0`` and inputs (N, 4)
        (in the coordinates of ``origin``)."""
        n, N, nxv, nuv = self._n, self._N, self._nxv, self._nuv
        states = np.empty((N + 1, n))
        states[0] = dx0
        states[1:] = z[:nxv].reshape(N, n)
        states += origin
        v = z[nxv:nxv + nuv].reshape(self._M, NU)
        if self._M == N:              # every step has its own move: no blocking to expand
            return states, v + self.model.u_op
        return states, v[self.block] + self.model.u_op

    def max_slack(self, z: np.ndarray) -> float:
        """Largest slack in z: the largest predicted violation of a soft limit (0 if none)."""
        return float(z[self._nxv + self._nuv:].max()) if self.ns else 0.0

    @property
    def size(self) -> tuple[int, int, int]:
        """(variables, constraints, nonzeros of A)."""
        return self.nz, self.A.shape[0], self.A.nnz


__all__ = ["MpcQp"]
