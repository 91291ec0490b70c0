"""OSQP behind the MPC: set up once, data updated and warm-started every step.

OSQP checks every update against its data limit and replaces the SIGINT handler during a
solve; this wrapper turns both into an unsolved step instead of a stale "solved" result or a
lost Ctrl-C.

Per step it calls OSQP's extension object (``OSQP._solver``, osqp 1.x, pinned) directly: the
Python wrapper's ``update`` allocates the clipped bounds and looks its constant up through
importlib on every call, and its ``solve`` copies every info field into a namespace (together
about 20 us of a 50 Hz step). The data handed over and the results are the same.
"""

from __future__ import annotations

import math
import os
import signal
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp

from quad_mpc.mpc.config import MpcConfig
from quad_mpc.mpc.errors import SolverError
from quad_mpc.mpc.qp import MpcQp
from quad_sim.errors import ConfigError

#: OSQP treats data beyond this as infinite (OSQP_INFTY): ``update`` refuses it, prints
#: "Problem data validation" and keeps the previous data, so that ``solve`` would report the
#: previous step's solution as "solved". Such a step is handled as a failed solve instead.
OSQP_DATA_LIMIT = 1e30
_SOLVED_ACCURATE = int(osqp.SolverStatus.OSQP_SOLVED)
_SOLVED = (_SOLVED_ACCURATE, int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
_NON_CVX = int(osqp.SolverStatus.OSQP_NON_CVX)


@dataclass(eq=False, slots=True)   # made every step: slots (cheap), not frozen (slow)
class QpSolution:
    """The outcome of one solve.

    Attributes
    ----------
    z : ndarray, shape (nz,), or None
        The primal solution; None unless OSQP solved (accurately or not) to finite numbers.
    accurate : bool
        OSQP "solved" (not "solved inaccurate").
    status : str
        OSQP's status string.
    iterations : int
    run_time : float
        OSQP run time (update + solve + polish) [s].
    objective : float
        ``z^T H z + q^T z`` (OSQP's objective value).
    """

    z: np.ndarray | None
    accurate: bool
    status: str
    iterations: int = 0
    run_time: float = 0.0
    objective: float = math.nan


class QpSolver:
    """OSQP on an :class:`MpcQp`, remembering the last solution for the next warm start.

    Parameters
    ----------
    qp : MpcQp
    config : MpcConfig
        Supplies the OSQP settings.

    Raises
    ------
    SolverError
        OSQP refused the problem.
    """

    def __init__(self, qp: MpcQp, config: MpcConfig) -> None:
        self.qp, self.config = qp, config
        self._osqp = osqp.OSQP()
        try:
            self._osqp.setup(P=qp.P, q=qp.q.copy(), A=qp.A, l=qp.l.copy(), u=qp.u.copy(),
                             **config.osqp_settings())
        except Exception as exc:  # osqp raises ValueError / OSQPException on bad data
            raise SolverError(f"OSQP setup failed: {exc}") from exc
        self._ext = self._osqp._solver
        # OSQP's infinity: what the wrapper's update clips the bounds to (into these buffers).
        self._inf = float(osqp.constant("OSQP_INFTY"))
        self._l = np.empty_like(qp.l)
        self._u = np.empty_like(qp.u)
        self.reset()

    def reset(self) -> None:
        """Forget the last solution and start cold, with the configured step size."""
        self.forget()
        # Adaptive rho changes OSQP's step size during solves: set it back, or a reset
        # controller would not repeat a fresh one's solves (measured: 0.047 apart in u).
        self._osqp.update_settings(rho=self.config.rho)
        self.cold_start()

    def forget(self) -> None:
        """Do not warm-start from the last solution (e.g. it was in another frame)."""
        self._z: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._origin: np.ndarray | None = None

    @property
    def solution(self) -> np.ndarray | None:
        """The last good primal solution, the next warm start (None after :meth:`forget`)."""
        return self._z

    def cold_start(self) -> None:
        """Warm start from zero (duals: :meth:`MpcQp.cold_duals`)."""
        self._osqp.warm_start(x=np.zeros(self.qp.nz), y=self.qp.cold_duals())

    def update_settings(self, **settings: Any) -> None:
        """Change OSQP settings at run time.

        Raises
        ------
        ConfigError
            Unknown setting or a time limit not below Ts.
        """
        if "time_limit" in settings and not 0.0 < float(settings["time_limit"]) < self.config.Ts:
            raise ConfigError(f"time_limit must be in (0, Ts = {self.config.Ts}) s")
        try:
            self._osqp.update_settings(**settings)
        except ValueError as exc:
            raise ConfigError(f"bad OSQP setting: {exc}") from None

    def set_deterministic(self, on: bool = True) -> None:
        """Bound each solve by ``max_iter`` only (on) or also by ``config.time_limit``."""
        self._osqp.update_settings(time_limit=1e10 if on else self.config.time_limit)

    def load(self) -> bool:
        """Hand the QP's current q, l, u to OSQP; False (nothing handed) if they are beyond
        :data:`OSQP_DATA_LIMIT`."""
        qp = self.qp
        if not qp.data_below(OSQP_DATA_LIMIT):
            return False
        np.maximum(qp.l, -self._inf, out=self._l)
        np.minimum(qp.u, self._inf, out=self._u)
        self._ext.update_data_vec(q=qp.q, l=self._l, u=self._u)
        return True

    def warm_start_shifted(self, origin: np.ndarray) -> bool:
        """Warm-start from the last solution shifted one step; False if there is none.

        ``origin`` (12,) is this step's origin of the deviation coordinates.
        """
        if self._z is None:
            return False
        z_ws, y_ws = self.qp.shifted(self._z, self._y, origin[0:3] - self._origin)
        self._ext.warm_start(z_ws, y_ws)
        return True

    def warm_start(self, z: np.ndarray) -> None:
        """Warm-start the primal from ``z`` (duals: :meth:`MpcQp.cold_duals`)."""
        self._osqp.warm_start(x=z, y=self.qp.cold_duals())

    def solve(self, origin: np.ndarray) -> QpSolution:
        """Solve the loaded QP; remember a good solution (about ``origin``) for the next step."""
        ext = self._ext
        ext.solve()
        info = ext.info
        status_val = info.status_val
        if status_val == osqp.SolverStatus.OSQP_SIGINT:
            # OSQP replaced the SIGINT handler during the solve and swallowed the signal:
            # hand it on, so that Python's handler (KeyboardInterrupt, a node's stop flag)
            # runs as if the solver had not been there. The step itself is a failed solve.
            # Process-directed (not raise_signal): a node blocks SIGINT in this thread and
            # takes it in a dedicated waiting thread.
            os.kill(os.getpid(), signal.SIGINT)
        z = None
        if status_val in _SOLVED:
            sol = ext.solution
            x, y = sol.x, sol.y                      # fresh copies, made by the extension
            if x is not None and math.isfinite(x.sum()) and math.isfinite(y.sum()):
                z = x
                self._z, self._y, self._origin = x, y, origin[0:3]
        objective = math.nan if status_val == _NON_CVX else float(info.obj_val)
        return QpSolution(z=z, accurate=status_val == _SOLVED_ACCURATE,
                          status=str(info.status), iterations=int(info.iter),
                          run_time=float(info.run_time), objective=objective)


__all__ = ["OSQP_DATA_LIMIT", "QpSolution", "QpSolver"]
