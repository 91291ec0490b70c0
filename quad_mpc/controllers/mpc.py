"""The MPC as a controller plugin (name ``mpc``): ``mpc.model`` selects the model."""

from __future__ import annotations

from typing import Any

from quad_sim.config.base import build
from quad_mpc.config.mpc import MpcSchema
from quad_mpc.controllers.base import PipelineController
from quad_mpc.mpc import MpcConfig
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams


class MpcController(PipelineController):
    """The MPC of ``docs/controller.md`` with its estimator.

    ``settings`` are the ``mpc`` section (:class:`~quad_mpc.config.mpc.MpcSchema`);
    ``settings.model`` selects the model (:mod:`quad_mpc.mpc.models`): ``hover`` (the
    paper's linear MPC, Kalman filter), ``ltv`` (re-linearized along the plan, EKF) or
    ``nmpc`` (CasADi + IPOPT, EKF). ``settings.Ts`` must equal ``Ts``.

    Examples
    --------
    >>> from quad_sim.params import VehicleParams
    >>> c = MpcController(VehicleParams(), 0.02, {"N": 10, "M": 10})
    >>> out = c.update(0.0, [0.0] * 6, None)
    >>> out.result.u.shape
    (4,)
    """

    Settings = MpcSchema

    def __init__(self, vehicle: VehicleParams, Ts: float, settings: Any = None,
                 **context: Any) -> None:
        if settings is None or isinstance(settings, dict) and "Ts" not in settings:
            settings = {**(settings or {}), "Ts": Ts}
        super().__init__(vehicle, Ts, settings, **context)
        config = build(MpcConfig, self.settings)
        if round(config.Ts * 1e9) != round(self.Ts * 1e9):
            raise ConfigError(f"mpc.Ts ({config.Ts} s) must equal the control period "
                              f"({self.Ts} s)")
        self.mpc_config = config
        self.pipeline = self._pipeline(config)


__all__ = ["MpcController"]
