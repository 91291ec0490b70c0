"""The fallback ladder after a failed solve: the previous plan, shifted, then the LQR.

For up to K = ``fallback_steps`` steps after the last good solve, its plan shifted by the steps
since is applied (it was feasible and is still the best guess); after that, or without a plan,
the discrete LQR of the rate-augmented model (gain from :func:`rate_augmented_dare`) steers
towards the step's target.
"""

from __future__ import annotations

import numpy as np

from quad_mpc.heading import HeadingFrame
from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.result import MpcStatus
from quad_sim.state import NU, NX


class FallbackLadder:
    """The last good plan and what to apply instead of a failed solve.

    Parameters
    ----------
    model : LinearModel
    horizon : int
        N, the length of the plans [steps].
    fallback_steps : int
        K: how many steps after the last good solve its shifted plan is applied.
    gain : ndarray, shape (4, 16)
        LQR gain K: ``du = -K ([dx; du_prev] - xi_target)``.
    u_lb, u_ub : ndarray, shape (4,)
        Input bounds (absolute) the LQR roll-out is clipped to.
    """

    def __init__(self, model: LinearModel, horizon: int, fallback_steps: int,
                 gain: np.ndarray, u_lb: np.ndarray, u_ub: np.ndarray) -> None:
        self.model, self.horizon, self.fallback_steps = model, horizon, fallback_steps
        self.gain = gain
        self._lo, self._hi = u_lb - model.u_op, u_ub - model.u_op
        self.reset()

    def reset(self) -> None:
        """Forget the plan."""
        self._plan_states: np.ndarray | None = None
        self._plan_inputs: np.ndarray | None = None
        self.plan_age = 0

    def remember(self, states: np.ndarray, inputs: np.ndarray) -> None:
        """Keep a good plan (world coordinates, states (N+1, 12), inputs (N, 4))."""
        self._plan_states, self._plan_inputs, self.plan_age = states, inputs, 0

    def step(self, x_world: np.ndarray, dx0: np.ndarray, du_prev: np.ndarray,
             xi_target: np.ndarray, w: np.ndarray, origin: np.ndarray, frame: HeadingFrame
             ) -> tuple[MpcStatus, np.ndarray, np.ndarray, np.ndarray]:
        """The next rung: one step on the shifted plan, or the LQR.

        Parameters
        ----------
        x_world : ndarray, shape (12,)
            State estimate (world coordinates).
        dx0, du_prev, xi_target, w, origin : ndarray
            State and previous input (deviations), target (16,), disturbance term and origin of
            the deviation coordinates, all in the heading frame ``frame``.
        frame : HeadingFrame

        Returns
        -------
        status : MpcStatus
            SHIFTED_PLAN or FALLBACK_LQR.
        states : ndarray, shape (N+1, 12)
            The plan used (world coordinates, starting at ``x_world``).
        inputs : ndarray, shape (N, 4)
        u_cmd : ndarray, shape (4,)
            The input to apply (finite, not yet clipped to the bounds).
        """
        self.plan_age += 1
        a = self.plan_age
        if self._plan_inputs is not None and a <= min(self.fallback_steps, self.horizon - 1):
            status = MpcStatus.SHIFTED_PLAN
            inputs = np.vstack([self._plan_inputs[a:],
                                np.repeat(self._plan_inputs[-1:], a, axis=0)])
            states = np.vstack([self._plan_states[a:],
                                np.repeat(self._plan_states[-1:], a, axis=0)])
            u_cmd = inputs[0]
        else:
            status = MpcStatus.FALLBACK_LQR
            states, inputs, u_cmd = self.lqr_rollout(dx0, du_prev, xi_target, w, origin)
            states = frame.states_out(states)
        states[0] = x_world
        if not np.all(np.isfinite(u_cmd)):
            u_cmd = np.array(self.model.u_op)
        return status, states, inputs, u_cmd

    def lqr_rollout(self, dx0: np.ndarray, du_prev: np.ndarray, xi_target: np.ndarray,
                    w: np.ndarray, origin: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Discrete LQR (rate-augmented, gain computed once) on the linear model, N steps.

        Returns
        -------
        states : ndarray, shape (N+1, 12)
            Predicted states (absolute) with the clipped LQR inputs.
        inputs : ndarray, shape (N, 4)
            The clipped LQR inputs (absolute).
        u0 : ndarray, shape (4,)
            The unclipped first LQR input (the controller's final clip reports it).
        """
        model, N = self.model, self.horizon
        xi = np.concatenate([dx0, du_prev])
        states = np.empty((N + 1, NX))
        inputs = np.empty((N, NU))
        lo, hi = self._lo, self._hi
        u0 = None
        for i in range(N):
            u_i = xi[NX:] - self.gain @ (xi - xi_target)
            if u0 is None:
                u0 = u_i + model.u_op
            u_i = np.clip(u_i, lo, hi)
            states[i] = xi[:NX]
            inputs[i] = u_i
            xi = np.concatenate([model.Ad @ xi[:NX] + model.Bd @ u_i + w, u_i])
        states[N] = xi[:NX]
        states += origin
        inputs += model.u_op
        return states, inputs, u0


__all__ = ["FallbackLadder"]
