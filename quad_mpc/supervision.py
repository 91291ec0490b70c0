"""The controller's supervision beside :class:`~quad_mpc.pipeline.ControlPipeline`: which
inputs it takes, when it answers, what it answers when it cannot control, and its totals.

ROS-free (``mpc_node`` maps callbacks and timers onto it; time is passed in). The rules:

- measurement stamps (:class:`~quad_mpc.stamps.StampGuard` ``measurements``): duplicate, out
  of order, out of range (the answer's stamps up to stamp + (N + 1) Ts must fit a
  builtin_interfaces/Time), future (past the previous stamp + tolerance in lockstep, past the
  clock + tolerance where a clock relates), stale (realtime: older than clock - state_timeout);
- reference order (``references``): by (stamp, revision); range and clock rules on the stamps;
  revisions skipped in between are counted as lost;
- wait for the reference (lockstep, ``wait_for_reference``): the answer to a measurement that
  comes before any reference is deferred until one comes, at most ``reference_wait`` s;
- realtime: a measurement older than ``state_timeout`` (or marked stale by a deadline miss or a
  lost source) is answered with the safe command (MODE_STALE_STATE); past the reference's end
  by more than ``reference_timeout``, hold position (MODE_STALE_REFERENCE);
- the safe command: level attitude, hover thrust; every command inside the input bounds.

Example
-------
>>> import numpy as np
>>> from quad_sim.params import VehicleParams
>>> sup = Supervisor(VehicleParams(), 20_000_000, 30, realtime=False, wait_for_reference=True)
>>> sup.take(0, np.zeros(6), wall=0.0).kind          # no reference yet: deferred
'defer'
>>> sup.due(wall=0.5, reference_wait=1.0) is None, sup.due(wall=1.5, reference_wait=1.0).kind
(True, 'control')
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_mpc.modes import ControlMode
from quad_mpc.mpc import MpcStatus as CoreStatus
from quad_mpc.stamps import MAX_REVISION_KEY, Cause, StampGuard, representable, revision_key
from quad_sim.params import VehicleParams

__all__ = ["Answer", "ShiftedReference", "Supervisor"]


class ShiftedReference:
    """A reference whose trajectory time zero is at time ``offset`` [s]."""

    def __init__(self, traj, offset: float) -> None:
        self.traj, self.offset = traj, offset

    def sample_many(self, times):
        return self.traj.sample_many(np.asarray(times, dtype=float) - self.offset)


@dataclass(frozen=True)
class Answer:
    """What to do with a measurement now.

    kind : str
        ``control`` (step the pipeline on ``stamp``, ``y`` with ``reference``; ``mode``: a
        mode to report instead of the solver's), ``safe`` (publish the safe command for
        ``stamp`` with ``mode``), ``defer`` (wait for the reference), ``latest`` (realtime:
        kept for the timer).
    """

    kind: str
    stamp: int = 0
    y: Any = None
    reference: Any = None
    mode: ControlMode | None = None
    note: str = ""


class Supervisor:
    """Supervision of one controller (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        The controller's nominal vehicle (hover thrust, input bounds).
    ts_ns : int
        Control period [ns].
    horizon : int
        Prediction horizon N (the answer's stamps reach stamp + (N + 1) Ts).
    realtime : bool
        Realtime mode (else lockstep).
    wait_for_reference : bool
        Lockstep: defer the answer until a reference is held.
    state_timeout, reference_timeout : float
        Realtime staleness limits [s].
    stamp_tolerance_ns : int
        How far past the clock (or the previous stamp, lockstep) a stamp may lie [ns].
    """

    def __init__(self, vehicle: VehicleParams, ts_ns: int, horizon: int, *, realtime: bool,
                 wait_for_reference: bool = True, state_timeout: float = 0.5,
                 reference_timeout: float = 1.0, stamp_tolerance_ns: int = 10 ** 9) -> None:
        self.ts_ns, self.realtime = int(ts_ns), realtime
        self.wait_for_reference = wait_for_reference
        self.state_timeout, self.reference_timeout = state_timeout, reference_timeout
        self.lower, self.upper = vehicle.input_bounds()
        self._bounds = list(zip(self.lower.tolist(), self.upper.tolist()))
        self.safe_u = np.array([vehicle.hover_thrust, 0.0, 0.0, 0.0])
        tolerance = int(stamp_tolerance_ns)
        self.measurements = StampGuard(
            tolerance, max_age_ns=int(round(state_timeout * 1e9)) if realtime else None,
            step_limit_ns=None if realtime else tolerance,
            margin_ns=(int(horizon) + 1) * self.ts_ns, grid_ns=self.ts_ns)
        # ordered by (stamp, revision); the range and clock rules apply to the stamps
        self.references = StampGuard(tolerance, max_ns=MAX_REVISION_KEY)
        self.revisions_skipped = 0   # superseded in a depth-1 latched queue before arrival
        self.counters = {"solver_failures": 0, "fallbacks": 0, "rejected": 0}
        self.reference: Any = None
        self.reference_end = math.inf     # time [s] of the reference's last sample
        self.pending: tuple | None = None   # deferred (stamp_ns, y, wall)
        self.latest: tuple | None = None    # realtime: (stamp_ns, y, wall received)
        self.stale_since = -math.inf        # realtime: deadline miss / source lost (wall)
        self.last_stamp: int | None = None  # the last stamp answered
        self._totals_key: tuple | None = None
        self._totals_value: dict = {}

    # ------------------------------------------------------------------ references
    def check_reference(self, stamp_ns: int, start_ns: int, revision: int,
                        now_ns: int | None) -> Cause | None:
        """The verdict on a reference's (stamp, revision): None = accepted (counted)."""
        if not (representable(stamp_ns) and representable(start_ns)):
            return self.references.reject(Cause.OUT_OF_RANGE)
        if now_ns is not None and stamp_ns > now_ns + self.references.tolerance_ns:
            return self.references.reject(Cause.FUTURE)
        last = self.references.last_ns
        key = revision_key(stamp_ns, revision)
        cause = self.references.check(key)
        if cause is None and last is not None and last >> 32 == stamp_ns and key - last > 1:
            self.revisions_skipped += key - last - 1
        return cause

    def set_reference(self, traj, start_ns: int) -> None:
        """Hold ``traj`` (samples ``traj.t0 + k traj.dt``) starting at ``start_ns``."""
        offset = start_ns * 1e-9
        self.reference = traj if start_ns == 0 else ShiftedReference(traj, offset)
        self.reference_end = offset + traj.t0 + traj.dt * (len(traj.positions) - 1)

    # ------------------------------------------------------------------ measurements
    def answerable(self, stamp_ns: int) -> bool:
        """An answer's stamps fit a builtin_interfaces/Time (a bad input may get the safe
        command)."""
        return representable(stamp_ns + self.measurements.margin_ns)

    def take(self, stamp_ns: int, y, wall: float) -> Answer:
        """An accepted measurement: answer now, defer it, or keep it (realtime)."""
        if self.realtime:
            self.latest = (stamp_ns, y, wall)
            return Answer("latest")
        if self.reference is None and self.wait_for_reference:
            self.pending = (stamp_ns, y, wall)
            return Answer("defer")
        return Answer("control", stamp_ns, y, self.reference)

    def due(self, wall: float, reference_wait: float) -> Answer | None:
        """The deferred answer, if it is due now (a reference came, or the wait ran out)."""
        if self.pending is None:
            return None
        stamp, y, since = self.pending
        if self.reference is None and wall - since <= reference_wait:
            return None
        self.pending = None
        note = "" if self.reference is not None else \
            "no reference within reference_wait_timeout: hovering"
        return Answer("control", stamp, y, self.reference, note=note)

    def mark_stale(self, wall: float) -> bool:
        """Realtime: the latest measurement is stale from now on (deadline missed, source
        lost). True if the caller should answer at once (it was fresh until now)."""
        if not self.realtime or self.latest is None:
            return False
        already = self.latest[2] <= self.stale_since
        self.stale_since = wall
        return not already

    def tick(self, now_ns: int, wall: float) -> Answer | None:
        """Realtime, every Ts: the answer from the latest measurement (or the safe one)."""
        if self.latest is None:
            return None
        stamp, y, received = self.latest
        if received <= self.stale_since or wall - received > self.state_timeout:
            return Answer("safe", max(stamp, now_ns), mode=ControlMode.STALE_STATE)
        ref = self.reference
        stale_ref = ref is not None and now_ns * 1e-9 > self.reference_end + \
            self.reference_timeout
        return Answer("control", stamp, y, None if stale_ref else ref,
                      ControlMode.STALE_REFERENCE if stale_ref else None)

    # ------------------------------------------------------------------ outputs
    def bounded(self, u: np.ndarray) -> np.ndarray | None:
        """``u`` clipped into the input bounds, or None if it is inside already (a NaN
        fails the comparisons too: the last line of defence, the core clips already)."""
        if all(lo <= v <= hi for v, (lo, hi) in zip(u.tolist(), self._bounds)):
            return None
        return np.clip(np.nan_to_num(u, nan=0.0), self.lower, self.upper)

    def solved(self, stamp_ns: int, status: CoreStatus, fallback: bool) -> bool:
        """Count one answered step; True if the solver failed (shifted plan or LQR) or the
        controller plugin faulted (its command replaced by the safe one)."""
        self.last_stamp = stamp_ns
        failed = status in (CoreStatus.SHIFTED_PLAN, CoreStatus.FALLBACK_LQR,
                            CoreStatus.CONTROLLER_FAULT)
        self.counters["solver_failures"] += int(failed)
        self.counters["fallbacks"] += int(bool(fallback))
        return failed

    def safe(self) -> np.ndarray:
        """The safe command (counted as a fallback)."""
        self.counters["fallbacks"] += 1
        return self.safe_u

    def rejected(self) -> int:
        """Count one rejected input (malformed, non-finite, refused by the pipeline)."""
        self.counters["rejected"] += 1
        return self.counters["rejected"]

    def stop_stamp(self) -> int:
        """The stamp of the final safe command: the next control instant (0 before any)."""
        return self.last_stamp + self.ts_ns if self.last_stamp is not None else 0

    # ------------------------------------------------------------------ totals
    def lost(self, foreign_missing: int = 0) -> int:
        """Samples lost on the way: measurements missing from the Ts grid of accepted stamps,
        foreign senders' measurements missing from their numbers (``foreign_missing``), and
        skipped reference revisions."""
        return self.measurements.missing + foreign_missing + self.revisions_skipped

    def totals(self, foreign_missing: int = 0) -> dict:
        """The running totals of MpcStatus (recomputed only when a count changed)."""
        key = (self.measurements.rejected, self.references.rejected,
               self.measurements.missing, self.revisions_skipped, foreign_missing,
               *self.counters.values())
        if key != self._totals_key:
            by_cause = {c.value: self.measurements.counts[c.value]
                        + self.references.counts[c.value]
                        for c in Cause if c is not Cause.NOT_AWAITED}
            self._totals_key = key
            self._totals_value = {
                "solver_failures_total": self.counters["solver_failures"],
                "fallbacks_total": self.counters["fallbacks"],
                "rejected_inputs_total": self.counters["rejected"],
                "stamp_rejections_total": sum(by_cause.values()),
                **{f"rejected_{k}": v for k, v in by_cause.items()},
                "messages_lost_total": self.lost(foreign_missing)}
        return self._totals_value
