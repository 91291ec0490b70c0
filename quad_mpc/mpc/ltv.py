"""Linear time-varying MPC: one QP per step along the re-linearized nonlinear model.

Each step (a real-time iteration) the vector field is linearized at every point of the
previous plan shifted by one step (along the targets on the first step and after a fallback),
each linearization
``dx/dt = f_i + A_i (x - xb_i) + B_i (u - ub_i)`` is discretized exactly by zero-order hold
(one matrix exponential of ``[[A_i, B_i, f_i], [0, 0, 0]] Ts`` per point), and the QP::

    z = [x_1 .. x_N (12 N) | u_0 .. u_{N-1} (4 N) | s (n_limits N)]
    x_{i+1} = Ad_i x_i + Bd_i u_i + c_i,   c_i = xb_i + e_i - Ad_i xb_i - Bd_i ub_i

with the cost of :mod:`quad_mpc.mpc.tracking`, the input box, optional per-motor rows and the
soft limits, is solved once: by OSQP (``mpc.solver: osqp``) or, condensed onto the moves, by
DAQP (``mpc.solver: daqp``, :mod:`quad_mpc.mpc.ltv_dense`). For OSQP the sparsity pattern of
the constraint matrix (dense ``Ad_i``, ``Bd_i`` blocks) and of the Hessian (dense terminal block)
is fixed at setup, so a step only rewrites their values (``update(Ax=..., Px=...)``) and the
vectors.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.errors import SolverError
from quad_mpc.mpc.ltv_dense import CondensedLtvQp
from quad_mpc.mpc.symbolic import Linearization
from quad_mpc.mpc.tracking import TrackingController
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX

_INF = math.inf


class _Triplets:
    """A sparse matrix assembled from (row, col, value) blocks whose pattern is fixed.

    ``csc(values)`` maps the triplet values to the CSC data array of the fixed pattern (every
    listed entry stays structural even when its value is 0, as OSQP's ``update`` needs).
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.size = 0

    def add(self, r0: int, c0: int, block: np.ndarray) -> slice:
        """Add a dense block at (r0, c0); returns its slice in the value vector."""
        block = np.atleast_2d(np.asarray(block, dtype=float))
        r, c = np.meshgrid(np.arange(block.shape[0]), np.arange(block.shape[1]), indexing="ij")
        self.rows.append((r0 + r).ravel())
        self.cols.append((c0 + c).ravel())
        self.vals.append(block.ravel())
        s = slice(self.size, self.size + block.size)
        self.size += block.size
        return s

    def upper(self, r0: int, block: np.ndarray) -> slice:
        """Add the upper triangle of a square block on the diagonal at (r0, r0), in the
        order of ``np.triu_indices``; returns its slice in the value vector."""
        block = np.asarray(block, dtype=float)
        r, c = np.triu_indices(block.shape[0])
        self.rows.append(r0 + r)
        self.cols.append(r0 + c)
        self.vals.append(block[r, c])
        s = slice(self.size, self.size + r.size)
        self.size += r.size
        return s

    def diagonal(self, r0: int, c0: int, values: np.ndarray) -> slice:
        """Add a diagonal at (r0, c0); returns its slice in the value vector."""
        values = np.asarray(values, dtype=float)
        k = np.arange(values.size)
        self.rows.append(r0 + k)
        self.cols.append(c0 + k)
        self.vals.append(values)
        s = slice(self.size, self.size + values.size)
        self.size += values.size
        return s

    def build(self) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """(matrix, values, permutation): ``matrix.data == values[permutation]``."""
        rows, cols = np.concatenate(self.rows), np.concatenate(self.cols)
        values = np.concatenate(self.vals)
        ids = sp.csc_matrix((np.arange(1, values.size + 1, dtype=float), (rows, cols)),
                            shape=self.shape)
        ids.sort_indices()
        perm = ids.data.astype(np.int64) - 1
        if perm.size != values.size:
            raise SolverError("internal error: duplicate entries in a fixed sparsity pattern")
        mat = sp.csc_matrix((values[perm], ids.indices.copy(), ids.indptr.copy()),
                            shape=self.shape)
        return mat, values, perm


class LtvController(TrackingController):
    """LTV MPC on OSQP or DAQP (see module docstring); verbs and result as
    :class:`MpcController`.

    Parameters
    ----------
    model : LinearModel
        The hover model (terminal weight, LQR fallback, disturbance maps).
    config : MpcConfig
    params : VehicleParams

    Raises
    ------
    ConfigError
        Inconsistent settings (see :class:`~quad_mpc.mpc.tracking.TrackingController`).
    SolverError
        OSQP refused the QP.
    """

    def __init__(self, model: LinearModel, config: MpcConfig, params: VehicleParams) -> None:
        super().__init__(model, config, params)
        N, n, m = config.N, NX, NU
        self._lin = Linearization(params, N)
        w = self.weights
        self._q = w.q_state
        self._wu2, self._wdu2 = w.wu2, w.wdu2
        nxv, nuv = n * N, m * N
        nlim = len(self.soft)
        ns = nlim * N
        self._nxv, self._nuv, self._ns = nxv, nuv, ns
        nz = nxv + nuv + ns
        self.nz = nz
        self._triu_x, self._triu_u = np.triu_indices(n), np.triu_indices(m)
        self._deterministic = False
        if config.solver == "daqp":
            self._dense: CondensedLtvQp | None = CondensedLtvQp(
                config, self._q, self._wu2, self._wdu2, self.soft, self.motor_matrix,
                self._u_lb, self._u_ub)
            return
        self._dense = None
        self._build_hessian(nz)
        self._build_constraints(nz)
        self._qvec = np.zeros(nz)
        self._qvec[nxv + nuv:] = config.soft_penalty
        self._osqp = osqp.OSQP()
        try:
            self._osqp.setup(P=self._P, q=self._qvec.copy(), A=self._A, l=self._l.copy(),
                             u=self._u.copy(), **config.osqp_settings())
        except Exception as exc:  # osqp raises ValueError / OSQPException on bad data
            raise SolverError(f"OSQP setup failed: {exc}") from exc

    # ------------------------------------------------------------------ setup
    def _build_hessian(self, nz: int) -> None:
        """Upper triangle of P = 2 H with a dense terminal block (its values change)."""
        N, n, m, nxv, nuv = self.config.N, NX, NU, self._nxv, self._nuv
        trip = _Triplets((nz, nz))
        q2 = 2.0 * self._q
        for i in range(N - 1):
            trip.upper(i * n, q2)
        last_x = trip.upper(nxv - n, q2)
        wu2, wdu2 = self._wu2, self._wdu2
        for j in range(N):
            diag = np.diag(2.0 * (wu2 + wdu2 * (2.0 if j < N - 1 else 1.0)))
            # The last input's block is dense: the terminal weight fills it.
            last_u = trip.upper(nxv + j * m, diag)
            if j < N - 1:
                trip.diagonal(nxv + j * m, nxv + (j + 1) * m, -2.0 * wdu2)
        cross = trip.add(nxv - n, nxv + nuv - m, np.zeros((n, m)))
        self._P, self._pvals, self._pperm = trip.build()
        self._pbase = self._pvals.copy()
        self._p_slices = (last_x, last_u, cross)

    def _set_terminal(self, p_term: np.ndarray) -> None:
        n = NX
        last_x, last_u, cross = self._p_slices
        v = self._pvals
        v[:] = self._pbase
        t2 = 2.0 * p_term
        v[last_x] += t2[:n, :n][self._triu_x]
        v[last_u] += t2[n:, n:][self._triu_u]
        v[cross] = t2[:n, n:].ravel()

    def _build_constraints(self, nz: int) -> None:
        cfg, N, n, m = self.config, self.config.N, NX, NU
        nxv, nuv, ns = self._nxv, self._nuv, self._ns
        rows = nxv + nuv + (nuv if cfg.motor_constraints else 0)
        soft_blocks = [(k, j, lo if sign > 0 else hi, sign)
                       for k, (j, lo, hi) in enumerate(self.soft)
                       for sign, b in ((1.0, lo), (-1.0, hi)) if not math.isinf(b)]
        rows += N * len(soft_blocks) + ns
        trip = _Triplets((rows, nz))
        lo, hi = np.zeros(rows), np.zeros(rows)
        trip.diagonal(0, 0, np.ones(nxv))
        self._ad_slices, self._bd_slices = [], []
        for i in range(N):
            if i > 0:
                self._ad_slices.append(trip.add(i * n, (i - 1) * n, np.zeros((n, n))))
            self._bd_slices.append(trip.add(i * n, nxv + i * m, np.zeros((n, m))))
        r = nxv
        trip.diagonal(r, nxv, np.ones(nuv))
        lo[r:r + nuv] = np.tile(self._u_lb, N)
        hi[r:r + nuv] = np.tile(self._u_ub, N)
        r += nuv
        if cfg.motor_constraints:
            for i in range(N):
                trip.add(r + i * m, nxv + i * m, self.motor_matrix)
            lo[r:r + nuv] = 0.0
            hi[r:r + nuv] = 1.0
            r += nuv
        self._position_rows: list[tuple[slice, bool, int, float]] = []
        for k, j, bound, sign in soft_blocks:
            idx = np.arange(N)
            for i in idx:
                trip.add(r + i, i * n + j, np.ones((1, 1)))
                trip.add(r + i, nxv + nuv + k * N + i, np.full((1, 1), sign))
            rs = slice(r, r + N)
            if sign > 0:
                lo[rs], hi[rs] = bound, _INF
            else:
                lo[rs], hi[rs] = -_INF, bound
            if j < 3:
                self._position_rows.append((rs, sign > 0, j, bound))
            r += N
        if ns:
            trip.diagonal(r, nxv + nuv, np.ones(ns))
            lo[r:r + ns], hi[r:r + ns] = 0.0, _INF
        self._A, self._avals, self._aperm = trip.build()
        self._l, self._u = lo, hi

    # ------------------------------------------------------------------ per step
    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only (on) or also by ``config.time_limit``."""
        self._deterministic = on
        if self._dense is not None:
            self._dense.set_deterministic(on)
            return
        self._osqp.update_settings(time_limit=1e10 if on else self.config.time_limit)

    def _forget(self) -> None:
        if getattr(self, "_dense", None) is not None:
            self._dense.cold_start()
        elif hasattr(self, "_osqp"):
            self._osqp.update_settings(rho=self.config.rho)
            self._osqp.warm_start(x=np.zeros(self.nz), y=np.zeros(self._A.shape[0]))

    def discretized(self, states: np.ndarray, inputs: np.ndarray, d_in: np.ndarray,
                    d_acc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ZOH of the affine linearizations at (states[i], inputs[i]), i = 0..N-1.

        Returns
        -------
        ad : ndarray, shape (N, 12, 12)
        bd : ndarray, shape (N, 12, 4)
        c : ndarray, shape (N, 12)
            Affine terms: ``x_{i+1} = ad[i] x_i + bd[i] u_i + c[i]``.
        """
        N, n, m = self.config.N, NX, NU
        xs, us = self.linearizable(states[:N], inputs)
        f, a, b = self._lin(xs, us, d_in, d_acc)
        aug = np.zeros((N, n + m + 1, n + m + 1))
        aug[:, :n, :n], aug[:, :n, n:n + m], aug[:, :n, -1] = a, b, f
        e = expm_stack(aug * self.config.Ts)
        ad, bd, ed = e[:, :n, :n], e[:, :n, n:n + m], e[:, :n, -1]
        c = xs + ed - np.einsum("kij,kj->ki", ad, xs) - np.einsum("kij,kj->ki", bd, us)
        return ad, bd, c

    def _solve(self, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
               xi_ref: np.ndarray, p_term: np.ndarray, d_in: np.ndarray, d_acc: np.ndarray,
               guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[Any, Any, tuple]:
        N, n, m = self.config.N, NX, NU
        nxv, nuv = self._nxv, self._nuv
        ad, bd, c = self.discretized(guess_x, guess_u, d_in, d_acc)
        if self._dense is not None:
            shift = np.zeros(n)
            shift[0:3] = self._origin
            return self._dense.solve(x0, ad, bd, c, x_ref, u_ref, xi_ref, p_term,
                                     self._u_prev, shift)
        v = self._avals
        for i, s in enumerate(self._ad_slices):
            v[s] = -ad[i + 1].ravel()
        for i, s in enumerate(self._bd_slices):
            v[s] = -bd[i].ravel()
        l, u = self._l, self._u
        rhs = c.copy()
        rhs[0] += ad[0] @ x0
        l[:nxv] = rhs.ravel()
        u[:nxv] = l[:nxv]
        for rows, lower, j, bound in self._position_rows:
            (l if lower else u)[rows] = bound - self._origin[j]   # positions: origin = x_hat
        self._set_terminal(p_term)
        q = self._qvec
        qx = q[:nxv].reshape(N, n)
        qx[:] = -2.0 * (x_ref @ self._q)
        qu = q[nxv:nxv + nuv].reshape(N, m)
        qu[:] = -2.0 * self._wu2 * u_ref
        u_prev = self._u_prev
        qu[0] -= 2.0 * self._wdu2 * u_prev
        g = -2.0 * (p_term @ xi_ref)
        qx[-1] += g[:n]
        qu[-1] += g[n:]
        const = float(np.einsum("ij,jk,ik->", x_ref, self._q, x_ref)
                      + np.einsum("ij,j,ij->", u_ref, self._wu2, u_ref)
                      + self._wdu2 @ (u_prev * u_prev) + xi_ref @ p_term @ xi_ref)
        self._osqp.update(q=q, l=l, u=u, Ax=v[self._aperm], Px=self._pvals[self._pperm])
        z_ws = np.zeros(self.nz)
        z_ws[:nxv] = guess_x[1:].ravel()
        z_ws[nxv:nxv + nuv] = guess_u.ravel()
        self._osqp.warm_start(x=z_ws)
        res = self._osqp.solve(raise_error=False)
        info = res.info
        ok = info.status_val in (osqp.SolverStatus.OSQP_SOLVED,
                                 osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        z = res.x
        text = str(info.status)
        if not ok or z is None or not np.all(np.isfinite(z)):
            return None, None, (text, info.iter, info.run_time, math.nan, False, math.nan)
        states = np.vstack([x0, z[:nxv].reshape(N, n)])
        inputs = z[nxv:nxv + nuv].reshape(N, m).copy()
        soft = float(z[nxv + nuv:].max()) if self._ns else 0.0
        accurate = info.status_val == osqp.SolverStatus.OSQP_SOLVED
        return states, inputs, (text, info.iter, info.run_time, info.obj_val + const,
                                accurate, max(soft, 0.0))

    @property
    def qp_size(self) -> tuple[int, int, int]:
        """(variables, constraints, nonzeros of A) of the QP (sparse OSQP form), or of the
        condensed DAQP form (constraints incl. the simple bounds, entries of its rows)."""
        if self._dense is not None:
            return self._dense.size
        return self.nz, self._A.shape[0], self._A.nnz


def expm_stack(m: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack of small matrices, shape (k, p, p).

    Scaling and squaring with the degree-16 Taylor polynomial evaluated by Paterson-Stockmeyer
    (7 batched products, plus one per halving). Why not ``scipy.linalg.expm``: on the LTV's
    stack of 30 17x17 matrices it took 3x as long (1.3 ms against 0.47 ms under load on the
    development machine). Accuracy: the scaled norm is <= 1, where the truncation error is
    below 1 / 17! = 2.8e-15 relative (``test/core/mpc/test_ltv.py`` checks it against scipy).
    """
    norm = float(np.abs(m).sum(axis=-2).max()) if m.size else 0.0
    s = max(0, math.ceil(math.log2(norm))) if norm > 1.0 else 0
    a = m * (0.5 ** s) if s else m
    eye = np.eye(m.shape[-1])
    a2 = a @ a
    a3 = a2 @ a
    a4 = a2 @ a2
    c = _TAYLOR

    def block(k: int) -> np.ndarray:
        return c[k] * eye + c[k + 1] * a + c[k + 2] * a2 + c[k + 3] * a3

    e = block(12) + c[16] * a4
    for k in (8, 4, 0):
        e = block(k) + a4 @ e
    for _ in range(s):
        e = e @ e
    return e


_TAYLOR = [1.0 / math.factorial(k) for k in range(17)]


__all__ = ["LtvController", "expm_stack"]
