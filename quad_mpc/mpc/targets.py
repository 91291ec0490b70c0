"""What the MPC steers towards each step: the previewed reference and the steady-state target.

The preview samples the reference at ``t_k + i Ts`` (i = 1..N), or latches a hold point when
there is none, and passes it through two governors that keep a far or sharply turning reference
inside the region where the linear model and the short horizon are valid. The target is the
steady state ``(x_s, u_s)`` that holds the tracked reference against the disturbance, plus the
feed-forward (roll, pitch, thrust) that the reference's velocity and acceleration need in the
linear model; it centres the input weight (every step), the terminal cost (step N) and the LQR
fallback (step 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_mpc.heading import HeadingFrame, wrap, wrap_array
from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig, float_array
from quad_sim.errors import ConfigError
from quad_sim.state import NX, PSI


def govern_distance(pos: np.ndarray, here: np.ndarray, dmax: float) -> np.ndarray:
    """Reference governor: pull reference points farther than ``dmax`` from ``here`` onto the
    sphere of radius ``dmax`` around it.

    Parameters
    ----------
    pos : ndarray, shape (N, 3)
        Previewed reference positions [m]; returned as is when none is too far.
    here : ndarray, shape (3,)
        Current position estimate [m].
    dmax : float
        Radius [m], > 0.
    """
    delta = pos - here
    dist2 = np.einsum("ij,ij->i", delta, delta)
    far = dist2 > dmax * dmax
    if far.any():
        pos = np.array(pos)
        pos[far] = here + delta[far] * (dmax / np.sqrt(dist2[far]))[:, None]
    return pos


def govern_yaw(yaw: np.ndarray, yaw_now: float, yaw_max: float) -> np.ndarray:
    """Yaw governor: the previewed yaw error, wrapped relative to the current yaw and clipped
    to +-``yaw_max`` [rad] (0 = no clip), shape (N,)."""
    err = wrap_array(yaw - yaw_now)
    if yaw_max:
        # np.clip's values, without its Python-level dispatch.
        np.minimum(np.maximum(err, -yaw_max, out=err), yaw_max, out=err)
    return err


def full_target(steady: np.ndarray, vel: np.ndarray, ff: np.ndarray) -> np.ndarray:
    """xi target [x (12); u (4)] (deviations): steady state + reference velocity + ff."""
    xi = np.array(steady)
    xi[3:6] += vel
    xi[6:8] += ff[:2]
    xi[NX] += ff[2]
    return xi


@dataclass(eq=False, slots=True)   # made every step: slots (cheap), not frozen (slow)
class StepTargets:
    """The targets of one step (deviation coordinates).

    Attributes
    ----------
    steady_end : ndarray, shape (16,)
        Steady state ``[x_s; u_s]`` for the reference at step N.
    ff : ndarray, shape (N, 3)
        Feed-forward (phi, theta, du1) of the reference at each step.
    xi_end : ndarray, shape (16,)
        Full target at step N (terminal cost).
    first : tuple of ndarray
        (steady state, reference velocity, feed-forward) at step 1, for :attr:`xi_first`.
    """

    steady_end: np.ndarray
    ff: np.ndarray
    xi_end: np.ndarray
    first: tuple[np.ndarray, np.ndarray, np.ndarray]

    @property
    def xi_first(self) -> np.ndarray:
        """Full target at step 1 (LQR fallback and initial guess), shape (16,)."""
        return full_target(*self.first)


class Targets:
    """Reference preview (with governors and the hold point) and steady-state targets.

    Parameters
    ----------
    model : LinearModel
    config : MpcConfig
    """

    def __init__(self, model: LinearModel, config: MpcConfig) -> None:
        self.model, self.config = model, config
        n, m = model.Bd.shape
        N, ny = config.N, len(model.tracked)
        self._N, self._ny = N, ny
        # Steady-state target: [[Ad - I, Bd], [C, 0]] [x_s; u_s] = [-w; r] (least squares).
        ad, bd, ct = model.Ad, model.Bd, model.C_track
        kkt = np.block([[ad - np.eye(n), bd], [ct, np.zeros((ny, m))]])
        target_map = np.linalg.pinv(kkt)
        self._target_w = -target_map[:, :n]           # multiplies w
        self._target_r = target_map[:, n:]            # multiplies r
        # Feed-forward: (phi, theta, du1) giving the reference acceleration at the reference
        # velocity through rows vx, vy, vz of the continuous model (invertible at hover).
        a_c, b_c = model.A, model.B
        self._a_vv = np.array(a_c[3:6, 3:6])
        self._ff_map = np.linalg.pinv(np.column_stack([a_c[3:6, 6], a_c[3:6, 7], b_c[3:6, 0]]))
        # Where each tracked output's reference comes from (position, velocity or yaw; the
        # reference of any other tracked state is its operating value, i.e. deviation 0).
        tracked = list(model.tracked)
        self._ref_pos = (np.array([k for k, i in enumerate(tracked) if i < 3], dtype=int),
                         np.array([i for i in tracked if i < 3], dtype=int))
        self._ref_vel = (np.array([k for k, i in enumerate(tracked) if 3 <= i < 6], dtype=int),
                         np.array([i - 3 for i in tracked if 3 <= i < 6], dtype=int))
        self._ref_yaw = tracked.index(PSI) if PSI in tracked else None
        self._xyz_psi = tracked == [0, 1, 2, PSI]
        self._preview = config.Ts * np.arange(1, N + 1)
        self._zeros_n3 = np.zeros((N, 3))
        self._zeros_n3.setflags(write=False)
        self.reset()

    def reset(self) -> None:
        """Forget the hold point."""
        self._hold: np.ndarray | None = None     # world state held without a reference

    @property
    def hold(self) -> np.ndarray | None:
        """The world state held while there is no reference (None while there is one)."""
        return self._hold

    def preview(self, t: float, x_hat: np.ndarray, reference: Any, origin: np.ndarray,
                frame: HeadingFrame, out: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """References at t + i Ts, i = 1..N, in the heading frame ``frame``.

        Parameters
        ----------
        t : float
            Current time [s].
        x_hat : ndarray, shape (12,)
            State estimate (absolute, heading frame).
        reference : object with ``sample_many(times)``, or None
            None holds the position and yaw of the first step without a reference.
        origin : ndarray, shape (12,)
            Origin of the deviation coordinates.
        frame : HeadingFrame
            The heading frame ``x_hat`` is in (the hold point is kept in world coordinates).
        out : ndarray, shape (N, ny), optional
            Where to write ``r_dev`` (a new array by default).

        Returns
        -------
        r_dev : ndarray, shape (N, ny)
            Tracked outputs in deviation coordinates (relative to ``origin``).
        vel, acc : ndarray, shape (N, 3)
            Reference velocity [m/s] and acceleration [m/s^2] (zero when holding); read-only
            (possibly views of the reference's own arrays).

        Raises
        ------
        ConfigError
            Reference samples of the wrong shape or not finite.
        """
        model, N = self.model, self._N
        if reference is None:
            if self._hold is None:
                self._hold = frame.states_out(x_hat)     # kept in world coordinates
            hold = frame.states_in(self._hold)
            pos = np.broadcast_to(hold[0:3], (N, 3))
            vel = acc = self._zeros_n3
            yaw = np.full(N, hold[PSI])
        else:
            self._hold = None
            pos, vel, acc, yaw = self._sample(reference, t)
        dmax = self.config.max_reference_distance
        if dmax > 0.0:
            pos = govern_distance(pos, x_hat[0:3], dmax)
        yaw_now = x_hat[PSI]
        yaw_err = govern_yaw(yaw, yaw_now, self.config.max_yaw_error)
        if self._xyz_psi:
            # The default outputs (x, y, z, psi): plain slices, no fancy indexing.
            r_dev = np.empty((N, 4)) if out is None else out
            np.subtract(pos, origin[0:3], out=r_dev[:, 0:3])
            r_dev[:, 3] = yaw_err
            r_dev[:, 3] += wrap(yaw_now - model.x_op[PSI])
            return r_dev, vel, acc
        if out is None:
            r_dev = np.zeros((N, self._ny))
        else:
            r_dev = out
            r_dev[:] = 0.0
        if self._ref_pos[0].size:
            r_dev[:, self._ref_pos[0]] = pos[:, self._ref_pos[1]] - origin[self._ref_pos[1]]
        if self._ref_vel[0].size:
            r_dev[:, self._ref_vel[0]] = vel[:, self._ref_vel[1]]
        if self._ref_yaw is not None:
            # Yaw error relative to the current yaw, expressed relative to the op yaw.
            r_dev[:, self._ref_yaw] = wrap(yaw_now - model.x_op[PSI]) + yaw_err
        return r_dev, vel, acc

    def _sample(self, reference: Any, t: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) and yaw (N,) of the reference, checked."""
        N = self._N
        window = getattr(reference, "grid_window", None)
        if window is not None:
            # A sampled reference on the control grid: its stored rows (validated finite
            # when it was built), the numbers sample_many would return, without the copies.
            rows = window(t, self.config.Ts, N)
            if rows is not None:
                return rows
        s = reference.sample_many(t + self._preview)
        pos = float_array("reference position samples", s.position)
        vel = float_array("reference velocity samples", s.velocity)
        acc = float_array("reference acceleration samples", s.acceleration)
        yaw = float_array("reference yaw samples", s.yaw)
        if (pos.shape != (N, 3) or vel.shape != (N, 3) or acc.shape != (N, 3)
                or yaw.shape != (N,)):
            raise ConfigError(f"reference.sample_many returned shapes {pos.shape}, "
                              f"{vel.shape}, {acc.shape}, {yaw.shape}; expected ({N}, 3) "
                              f"for position, velocity, acceleration and ({N},) for yaw")
        # One finiteness test for all four (a sum of finite numbers can only overflow).
        if not math.isfinite(pos.sum() + vel.sum() + acc.sum() + yaw.sum()):
            for name, arr in (("position", pos), ("velocity", vel),
                              ("acceleration", acc), ("yaw", yaw)):
                if not np.isfinite(arr).all():
                    raise ConfigError(f"reference {name} samples must be finite")
        return pos, vel, acc, yaw

    def steady(self, r_dev: np.ndarray, vel: np.ndarray, acc: np.ndarray,
               w: np.ndarray) -> StepTargets:
        """Steady-state and full targets for the previewed reference and disturbance term.

        Parameters
        ----------
        r_dev : ndarray, shape (N, ny)
            Tracked outputs (deviations), from :meth:`preview`.
        vel, acc : ndarray, shape (N, 3)
            Reference velocity [m/s] and acceleration [m/s^2].
        w : ndarray, shape (12,)
            Disturbance term of the prediction model.
        """
        steady = self._target_r @ r_dev[[-1, 0]].T            # (16, 2): steps N and 1
        steady += (self._target_w @ w)[:, None]
        ff = (acc - vel @ self._a_vv.T) @ self._ff_map.T       # (N, 3): phi, theta, du1
        return StepTargets(steady_end=steady[:, 0], ff=ff,
                           xi_end=full_target(steady[:, 0], vel[-1], ff[-1]),
                           first=(steady[:, 1], vel[0], ff[0]))


__all__ = ["StepTargets", "Targets", "full_target", "govern_distance", "govern_yaw"]
