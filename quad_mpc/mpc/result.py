"""What one MPC step produced: its status (:class:`MpcStatus`) and :class:`MpcResult`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class MpcStatus(enum.IntEnum):
    """Outcome of one controller step (0 = nominal; anything else is worth logging).

    OK            QP solved to tolerance; first move applied.
    INACCURATE    OSQP "solved inaccurate" (met relaxed tolerances); its first move applied.
    NO_REFERENCE  No reference: QP solved holding hover at the latched position and yaw.
    SHIFTED_PLAN  QP failed: the previous good plan, shifted, is applied (<= K steps).
    FALLBACK_LQR  QP failed and no usable plan: discrete LQR towards the reference/hold point.
    CONTROLLER_FAULT  The controller raised or returned a malformed command: the safe
    command (hover thrust, no torques) is applied (quad_mpc.controllers.guard).
    """

    OK = 0
    INACCURATE = 1
    NO_REFERENCE = 2
    SHIFTED_PLAN = 3
    FALLBACK_LQR = 4
    CONTROLLER_FAULT = 5


@dataclass(frozen=True, eq=False)
class MpcResult:
    """What one :meth:`MpcController.update` produced (all arrays absolute, SI).

    Attributes
    ----------
    u : ndarray, shape (4,)
        Input to apply now; always finite and inside ``params.input_bounds()``.
    status : MpcStatus
    solver_status : str
        OSQP's status string of this step's solve (e.g. "solved", "maximum iterations
        reached").
    iterations : int
        OSQP iterations of this step's solve.
    solve_time : float
        OSQP run time of this step (update + solve + polish) [s].
    cost : float
        Value of the MPC cost J of the returned plan (nan for fallbacks).
    fallback : bool
        True for SHIFTED_PLAN and FALLBACK_LQR.
    clipped : bool
        The final clip to the input bounds moved some input by more than 1e-3 of its range.
    predicted_states : ndarray, shape (N+1, 12)
        Predicted states x_0 (= x_hat) .. x_N of the plan actually used.
    predicted_inputs : ndarray, shape (N, 4)
        Predicted inputs u_0 .. u_{N-1} of that plan.
    clip_amount : float
        Largest change the final clip made to u (any size) [N or N m].
    soft_violation : float
        Largest slack, i.e. predicted violation of a soft limit (0 when all are met).
    """

    u: np.ndarray
    status: MpcStatus
    solver_status: str
    iterations: int
    solve_time: float
    cost: float
    fallback: bool
    clipped: bool
    predicted_states: np.ndarray
    predicted_inputs: np.ndarray
    clip_amount: float = 0.0
    soft_violation: float = 0.0


__all__ = ["MpcResult", "MpcStatus"]
