"""Linear MPC of the quadcopter (paper eqs. 19-37) as one sparse OSQP problem built once.

The problem (:mod:`~quad_mpc.mpc.config`, :mod:`~quad_mpc.mpc.cost`) becomes a QP whose
matrices are built once and whose vectors are set each step (:mod:`~quad_mpc.mpc.qp`,
solved by :mod:`~quad_mpc.mpc.solver`); each step's targets come from
:mod:`~quad_mpc.mpc.targets` and :mod:`~quad_mpc.mpc.disturbance`, and a failed solve goes
down the ladder of :mod:`~quad_mpc.mpc.fallback`. :class:`MpcController`
(:mod:`~quad_mpc.mpc.controller`) runs the steps and returns an :class:`MpcResult`.
"""

from quad_mpc.mpc.config import MAX_HORIZON, MAX_SCALING, MpcConfig
from quad_mpc.mpc.controller import MAX_STATE_MAGNITUDE, MpcController
from quad_mpc.mpc.errors import SolverError
from quad_mpc.mpc.result import MpcResult, MpcStatus

__all__ = ["MAX_HORIZON", "MAX_SCALING", "MAX_STATE_MAGNITUDE", "MpcConfig", "MpcController",
           "MpcResult", "MpcStatus", "SolverError"]
