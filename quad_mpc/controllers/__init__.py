"""Controllers: the interface (:mod:`~quad_mpc.controllers.base`), the registry by entry
point (:mod:`~quad_mpc.controllers.registry`), the safety net
(:mod:`~quad_mpc.controllers.guard`) and the built-in controllers ``mpc``, ``pid``, ``lqr``.
Writing one in a package of one's own: ``docs/guides/controllers.md``."""

from quad_mpc.controllers.base import (CommandError, Controller, NoSettings,
                                       PipelineController, StateFeedbackController)
from quad_mpc.controllers.guard import GuardedController, SafeController
from quad_mpc.controllers.registry import (DEFAULT, GROUP, ControllerLoadError,
                                           UnknownControllerError, installed, load, make)
# A plugin's settings are built from these (the schema's own types: descriptions, units, ranges).
from quad_sim.config.base import Flag, Real, Schema, quantity

__all__ = ["CommandError", "Controller", "ControllerLoadError", "DEFAULT", "Flag", "GROUP",
           "GuardedController", "NoSettings", "PipelineController", "Real", "SafeController",
           "Schema", "StateFeedbackController", "UnknownControllerError", "installed", "load",
           "make", "quantity"]
