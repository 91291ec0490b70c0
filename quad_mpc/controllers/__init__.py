"""Controllers: the interface (:mod:`~quad_mpc.controllers.base`), the registry by entry
point (:mod:`~quad_mpc.controllers.registry`), the safety net
(:mod:`~quad_mpc.controllers.guard`) and the built-in controllers ``mpc``, ``pid``, ``lqr``.
Writing one in a package of one's own: ``docs/controllers.md``."""

from quad_mpc.controllers.base import (CommandError, Controller, NoSettings,
                                       PipelineController, StateFeedbackController)
from quad_mpc.controllers.guard import GuardedController, SafeController
from quad_mpc.controllers.registry import (DEFAULT, GROUP, ControllerLoadError,
                                           UnknownControllerError, installed, load, make)

__all__ = ["CommandError", "Controller", "ControllerLoadError", "DEFAULT", "GROUP",
           "GuardedController", "NoSettings", "PipelineController", "SafeController",
           "StateFeedbackController", "UnknownControllerError", "installed", "load", "make"]
