"""The controller's reply to one control instant: the command, its status and the plan to
show, from the guarded controller, its :class:`~quad_mpc.supervision.Supervisor` and the
protocol's :class:`~quad_mpc.lockstep.ControllerSide`.

ROS-free (``mpc_node`` publishes the reply; encoding and transport are the node's). The rules:

- a control step: ``controller.update`` on the stamp [s]; a refused input (the core raises)
  is counted as a rejected input and answered with the safe command (MODE_INVALID_INPUT); a
  command outside the input bounds is clipped and the clipped one reported as applied; the
  step is counted (solver failures, fallbacks); the reported mode is the solver's unless the
  supervision names one;
- the safe command (level attitude, hover thrust) is reported as applied and counted as a
  fallback, with a status; the final one at shutdown (frame ``safe_stop``) has no status;
- the predicted path is shown at most every ``path_period_ns`` of stamps (at once again when
  the stamps go back, e.g. a new run).

Example
-------
>>> import numpy as np
>>> from quad_mpc.lockstep import ControllerSide
>>> from quad_mpc.modes import ControlMode
>>> from quad_mpc.supervision import Supervisor
>>> from quad_sim.params import VehicleParams
>>> class Hover:                      # the least a controller needs here
...     disturbance_model = "none"
...     def applied(self, u): pass
>>> sup = Supervisor(VehicleParams(), 20_000_000, 30, realtime=False)
>>> r = Responder(Hover(), sup, ControllerSide(0.02))
>>> reply = r.safe(0, ControlMode.INVALID_INPUT)
>>> reply.u.tolist() == sup.safe_u.tolist(), reply.status["fallbacks_total"]
(True, 1)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.lockstep import ControllerSide
from quad_mpc.modes import ControlMode, mode_of
from quad_mpc.stamps import clip
from quad_mpc.supervision import Supervisor
from quad_sim.errors import QuadError

__all__ = ["Reply", "Responder"]

BODY_FRAME = "base_frd"


@dataclass
class Reply:
    """What to publish for one control instant.

    stamp : int
        The stamp answered [ns].
    u : np.ndarray, shape (4,)
        The command [N, rad, rad, rad], finite and inside the input bounds.
    frame_id : str
        The command header's frame (``safe_stop`` for the final command).
    status : dict or None
        The MpcStatus fields (keywords of ``status_to_cdr``), None: no status.
    predicted : np.ndarray or None, shape (N + 1, 12)
        The predicted states to show now (NED), None: not this step.
    solve_time : float or None
        The solver's time [s] of a control step (None for the safe command).
    warning, quiet : str
        A line to log ("" none), throttled per kind ``quiet`` ("" not throttled).
    """

    stamp: int
    u: np.ndarray
    frame_id: str = BODY_FRAME
    status: dict | None = None
    predicted: np.ndarray | None = None
    solve_time: float | None = None
    warning: str = ""
    quiet: str = ""


class Responder:
    """The replies of one controller (module docstring).

    Parameters
    ----------
    controller : GuardedController
        The controller (``update``, ``applied``, ``disturbance_model``); replaceable
        (attribute ``controller``) when the parameters rebuild it.
    supervisor : Supervisor
        Its supervision (safe command, bounds, counters, totals).
    protocol : ControllerSide
        The protocol's controller side (foreign senders' lost inputs, re-sends).
    publish_path : bool
        Show the predicted path at all.
    path_period_ns : int
        Least stamp distance between two shown paths [ns].
    """

    def __init__(self, controller: Any, supervisor: Supervisor, protocol: ControllerSide, *,
                 publish_path: bool = True, path_period_ns: int = 0) -> None:
        self.controller, self.supervisor, self.protocol = controller, supervisor, protocol
        self.publish_path, self.path_period_ns = publish_path, int(path_period_ns)
        self.last_path_ns: int | None = None

    def totals(self) -> dict:
        """The running totals of MpcStatus."""
        return self.supervisor.totals(self.protocol.input_gaps.foreign_missing)

    def control(self, stamp: int, y: np.ndarray, reference: Any,
                mode: ControlMode | None = None) -> Reply:
        """Step the controller on the measurement ``y`` stamped ``stamp`` [ns]."""
        started = time.perf_counter()
        try:
            out = self.controller.update(stamp * 1e-9, y, reference)
        except (QuadError, ValueError, ArithmeticError) as exc:
            count = self.supervisor.rejected()
            reply = self.safe(stamp, ControlMode.INVALID_INPUT)
            reply.warning = clip(f"controller step rejected ({count} so far): {exc}")
            reply.quiet = "controller step rejected"
            return reply
        res = out.result
        u = res.u
        clipped = self.supervisor.bounded(u)
        if clipped is not None:
            u = clipped
            self.controller.applied(u)
        mode = mode_of(res.status) if mode is None else mode
        warning = ""
        if self.supervisor.solved(stamp, res.status, res.fallback):
            warning = (f"solver: {res.solver_status} -> {mode.text} ("
                       f"{self.supervisor.counters['solver_failures']} failures so far)")
        status = dict(
            mode=int(mode), mode_text=mode.text, solver_status=res.solver_status,
            iterations=int(res.iterations), solve_time=float(res.solve_time),
            step_time=float(time.perf_counter() - started),
            cost=float(res.cost) if math.isfinite(res.cost) else 0.0,
            fallback=bool(res.fallback), clipped=bool(res.clipped),
            disturbance_estimate=out.d_hat, disturbance_model=out.disturbance_model,
            predicted_length=len(res.predicted_states), **self.totals())
        return Reply(stamp, u, status=status, predicted=self._path(stamp, res),
                     solve_time=res.solve_time, warning=warning, quiet="solver")

    def _path(self, stamp: int, res) -> np.ndarray | None:
        if not self.publish_path or not (self.last_path_ns is None or stamp < self.last_path_ns
                                         or stamp - self.last_path_ns >= self.path_period_ns):
            return None
        self.last_path_ns = stamp
        return np.asarray(res.predicted_states)

    def safe(self, stamp: int, mode: ControlMode, *, stop: bool = False) -> Reply:
        """The safe command for ``stamp`` with ``mode``; ``stop``: the final one."""
        safe_u = self.supervisor.safe_u
        self.controller.applied(safe_u)
        if stop:   # shutting down: the command is marked, no step status
            return Reply(stamp, safe_u, frame_id=SAFE_STOP_FRAME)
        self.supervisor.safe()
        return Reply(stamp, safe_u, status=dict(
            mode=int(mode), mode_text=mode.text, fallback=True,
            disturbance_model=self.controller.disturbance_model, **self.totals()))

    def stop(self) -> Reply:
        """The final safe command: at the next control instant (0 before any)."""
        return self.safe(self.supervisor.stop_stamp(), ControlMode.STALE_STATE, stop=True)

    def summary(self) -> str:
        """The stop summary: totals, stamp verdicts, losses, re-sends."""
        sup, gaps = self.supervisor, self.protocol.input_gaps
        return (f"totals: {sup.counters}; measurement stamps: {sup.measurements.summary()}; "
                f"reference revisions: {sup.references.summary()}; messages lost: "
                f"{sup.lost(gaps.foreign_missing)} ({gaps.foreign_missing} of foreign "
                f"measurement senders); re-sent measurements answered again: "
                f"{self.protocol.repeats}; foreign measurement numbers up to "
                f"{gaps.foreign_numbered}")
