"""The MPC cost's squared weights and the infinite-horizon cost-to-go behind it.

Weights are squared, MATLAB style (paper eq. 25). The DARE of the rate-augmented system
``xi = [x; u_prev]`` (move ``du = u - u_prev``) gives both the terminal cost of the QP and the
gain of the LQR fallback, so that with M = N the unconstrained MPC is that LQR.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig
from quad_sim.errors import ConfigError


@dataclass(frozen=True, eq=False)
class CostWeights:
    """The squared weights of the stage cost (see :class:`MpcConfig` for their meaning).

    Attributes
    ----------
    wy2 : ndarray, shape (ny,)
        Tracked outputs.
    wv2 : ndarray, shape (3,)
        Velocity error (world NED).
    wu2, wdu2 : ndarray, shape (4,)
        Input (about its target) and input move.
    q_state : ndarray, shape (12, 12)
        State weight of the stage cost: tracked outputs plus velocities.
    """

    wy2: np.ndarray
    wv2: np.ndarray
    wu2: np.ndarray
    wdu2: np.ndarray
    q_state: np.ndarray

    @classmethod
    def from_config(cls, config: MpcConfig, model: LinearModel) -> "CostWeights":
        wy2 = np.square(config.output_weights)
        wv2 = np.square(config.velocity_weights)
        q_state = model.C_track.T @ np.diag(wy2) @ model.C_track
        q_state[3:6, 3:6] += np.diag(wv2)
        return cls(wy2=wy2, wv2=wv2, wu2=np.square(config.input_weights),
                   wdu2=np.square(config.input_rate_weights), q_state=q_state)

    @property
    def use_velocity(self) -> bool:
        """Some velocity weight is > 0."""
        return bool(np.any(self.wv2 > 0.0))

    @property
    def use_input(self) -> bool:
        """Some input weight is > 0."""
        return bool(np.any(self.wu2 > 0.0))


def rate_augmented_dare(model: LinearModel, weights: CostWeights
                        ) -> tuple[np.ndarray, np.ndarray]:
    """DARE of the rate-augmented system xi = [x; u_prev], move du = u - u_prev.

    Returns
    -------
    gain : ndarray, shape (4, 16)
        LQR gain K: ``du = -K (xi - xi_target)``.
    terminal : ndarray, shape (16, 16)
        Terminal weight ``P_inf - Q_xi`` on ``xi_N - xi_target``.

    Raises
    ------
    ConfigError
        The DARE has no stabilizing solution (e.g. too few tracked outputs).
    """
    n, m = model.Bd.shape
    ad, bd = model.Ad, model.Bd
    a = np.block([[ad, bd], [np.zeros((m, n)), np.eye(m)]])
    b = np.vstack([bd, np.eye(m)])
    q = scipy.linalg.block_diag(weights.q_state, np.diag(weights.wu2))
    # Without a rate weight on some input, a tiny one keeps R > 0 (the DARE needs it).
    r = np.diag(np.maximum(weights.wdu2, 1e-8))
    try:
        p = scipy.linalg.solve_discrete_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"LQR/terminal-cost DARE failed (are the tracked outputs enough "
                          f"to detect the plant?): {exc}") from None
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    return k, p - q


__all__ = ["CostWeights", "rate_augmented_dare"]
