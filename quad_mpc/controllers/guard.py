"""The safety net around a controller: a fault never reaches the plant.

:class:`GuardedController` steps any :class:`~quad_mpc.controllers.base.Controller` and checks
what comes back. A controller that raises (anything but :class:`ConfigError`, which refuses
the measurement or reference and is passed on), returns a command that is not 4 finite
numbers, or (real-time mode) takes longer than the control period is a *fault*: the step's
output is the safe command (hover thrust, level attitude torques zero) with status
``CONTROLLER_FAULT`` and ``fallback`` set, the controller is told that command was applied,
and the fault is counted (:attr:`GuardedController.faults`) with its reason. A controller that
could not be built at all is replaced by :class:`SafeController`, whose every step is such a
fault. ``mpc_node`` and the in-process loop both step a guarded controller, so a lockstep
simulator always receives a valid command and the run goes on.
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

from quad_mpc.controllers.base import Controller, CommandError, checked_command
from quad_mpc.mpc import MpcResult, MpcStatus
from quad_mpc.pipeline import StepOutput
from quad_sim.dynamics import hover_input
from quad_sim.errors import ConfigError
from quad_sim.state import NX


class SafeController(Controller):
    """Stands in for a controller that failed to build: every step is a fault (``reason``)."""

    def __init__(self, vehicle: Any, Ts: float, reason: str) -> None:
        super().__init__(vehicle, Ts)
        self.reason = reason

    def update(self, t: float, y: Sequence[float], reference: Any) -> StepOutput:
        raise CommandError(self.reason)

    def reset(self) -> None:
        """Nothing to forget."""


class GuardedController:
    """A controller whose faults are replaced by the safe command (see the module docstring).

    Parameters
    ----------
    controller : Controller
    budget : float, optional
        Real-time mode: the longest step [s] (the control period); a slower step is a fault.
        None (lockstep, in process): no time limit, the result never depends on load.

    Attributes
    ----------
    faults : int
        Faulty steps so far.
    last_fault : str
        The reason of the latest fault ("" before any).
    """

    def __init__(self, controller: Controller, budget: float | None = None) -> None:
        self.controller = controller
        self.budget = budget
        self.safe_u = hover_input(controller.vehicle)
        self.faults = 0
        self.last_fault = ""

    def update(self, t: float, y: Sequence[float], reference: Any) -> StepOutput:
        """``controller.update`` checked; a fault gives the safe output (never raises for
        one). ConfigError (the input refused) is raised as the controller raised it."""
        start = time.perf_counter()
        try:
            out = self.controller.update(t, y, reference)
            if not isinstance(out, StepOutput):
                raise CommandError(f"update must return a StepOutput, got "
                                   f"{type(out).__name__}")
            checked_command(out.result.u)
        except CommandError as exc:
            return self._fault(str(exc), y)
        except ConfigError:
            raise
        except Exception as exc:   # a plugin may fail in any way: a fault, not a crash
            return self._fault(f"{type(exc).__name__}: {exc}", y)
        elapsed = time.perf_counter() - start
        if self.budget is not None and elapsed > self.budget:
            return self._fault(f"step took {elapsed * 1e3:.1f} ms, over the control period "
                               f"{self.budget * 1e3:.1f} ms", y)
        return out

    def _fault(self, reason: str, y: Sequence[float]) -> StepOutput:
        self.faults += 1
        self.last_fault = reason
        self.controller.applied(self.safe_u)
        x_hat = np.full(NX, math.nan)
        try:
            x_hat[list(self.controller.measured)] = np.asarray(y, dtype=float)
        except (TypeError, ValueError, IndexError):
            pass
        result = MpcResult(u=self.safe_u.copy(), status=MpcStatus.CONTROLLER_FAULT,
                           solver_status=f"controller fault: {reason}"[:200], iterations=0,
                           solve_time=0.0, cost=math.nan, fallback=True, clipped=False,
                           predicted_states=np.nan_to_num(x_hat)[None, :],
                           predicted_inputs=self.safe_u[None, :])
        return StepOutput(result, x_hat, np.zeros(0), self.controller.disturbance_model)

    # The rest of the Controller interface, passed on.
    def reset(self) -> None:
        self.controller.reset()

    def applied(self, u: Sequence[float]) -> None:
        self.controller.applied(u)

    @property
    def disturbance_model(self) -> str:
        return self.controller.disturbance_model


__all__ = ["GuardedController", "SafeController"]
