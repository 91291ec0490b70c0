"""The controller model choice (``mpc.model``): which MPC a pipeline builds.

``hover``  :class:`~quad_mpc.mpc.controller.MpcController`, the linear MPC on the hover
           model (the paper's, with the heading frame), estimator: the Kalman filter.
``ltv``    :class:`~quad_mpc.mpc.ltv.LtvController`, re-linearized along its plan every step,
           one QP per step (OSQP, or DAQP on the condensed QP); estimator: the EKF
           (:mod:`quad_mpc.ekf`).
``nmpc``   :class:`~quad_mpc.mpc.nmpc.NmpcController`, CasADi + IPOPT, multiple shooting
           with RK4 (the optimality reference); estimator: the EKF.
"""

from __future__ import annotations

from typing import Any

from quad_mpc.linearization import LinearModel
from quad_mpc.mpc.config import MpcConfig
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

MODELS = ("hover", "ltv", "nmpc")


def check_model(name: Any) -> str:
    """``name`` if it is one of :data:`MODELS`, else ConfigError."""
    if not isinstance(name, str) or name not in MODELS:
        raise ConfigError(f"mpc.model must be one of {list(MODELS)}, got {name!r}")
    return name


def make_controller(model: LinearModel, config: MpcConfig, params: VehicleParams) -> Any:
    """The controller ``config.model`` names, on the hover ``model`` and vehicle ``params``.

    Raises
    ------
    ConfigError
        Unknown model name, CasADi/IPOPT not installed (``ltv``, ``nmpc``) or settings the
        model cannot use.
    """
    name = check_model(config.model)
    if name == "hover":
        from quad_mpc.mpc.controller import MpcController

        return MpcController(model, config, params)
    if name == "ltv":
        from quad_mpc.mpc.ltv import LtvController

        return LtvController(model, config, params)
    from quad_mpc.mpc.nmpc import NmpcController

    return NmpcController(model, config, params)


def uses_ekf(config: MpcConfig) -> bool:
    """Whether the model's estimator is the EKF (``ltv``, ``nmpc``)."""
    return check_model(config.model) != "hover"


__all__ = ["MODELS", "check_model", "make_controller", "uses_ekf"]
