"""The simulator side of the lockstep protocol: a state machine fed events, returning verdicts.

It holds no clock and no transport: every event carries the wall time ``now`` [s] (any
monotonic clock), and the caller (``sim_node``, ``closed_loop``, ``lockstep-check``) publishes,
advances the plant and ends the run as the returned verdicts say. docs/protocol.md specifies
the rules; the states:

AWAIT_CONFIRMATION
    The announcement is out; a confirmation with the run's token and Ts pairs the controller.
RUNNING
    Started, nothing awaited (realtime; or lockstep between a control and the next
    measurement).
AWAITING_CONTROL
    Lockstep: the measurement of t_k is out, its control is awaited. Re-sent every
    ``resend_period``; after ``timeout`` (once a re-send had its chance) ``hold`` or ``stop``.
ENDED
    The run is over (duration, timeout stop, lost controller, refusal).

Example
-------
>>> from quad_mpc.lockstep import Confirmation, SimulatorSide, Step
>>> sim = SimulatorSide(0.02, output_period=0.01, run_token=5, timeout=1.0, resend_period=0.3)
>>> sim.on_confirmation(Confirmation("/mpc_node", 0.02, 5).to_json()).kind
'paired'
>>> sim.start(); sim.measurement_sent(0, now=0.0)
1
>>> sim.tick(now=0.4)
<Step.RESEND: 'resend'>
>>> sim.screen_control(5, 0, 1, "base_frd").kind, sim.accept_control(0, now=0.5).kind
('take', 'apply')
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.lockstep.messages import (Announcement, Confirmation, ProtocolError,
                                        VersionMismatch, period_ns)
from quad_mpc.stamps import Cause, Pairing, SenderGaps, StampGuard

__all__ = ["PRESENCE_PERIOD", "SimState", "SimulatorSide", "Step", "Verdict"]

#: While a control is awaited, the caller looks for the paired controller among the control
#: topic's publishers this often [s] (a graph query: not on every step).
PRESENCE_PERIOD = 0.5


class SimState(str, Enum):
    AWAIT_CONFIRMATION = "await_confirmation"
    RUNNING = "running"
    AWAITING_CONTROL = "awaiting_control"
    ENDED = "ended"


class Step(str, Enum):
    """What :meth:`SimulatorSide.tick` and :meth:`SimulatorSide.controller_absent` ask for."""

    NONE = "none"
    RESEND = "resend"            # publish the awaited measurement again, unchanged
    HOLD = "hold"                # timeout, on_timeout hold: advance one period holding the input
    STOP_SILENT = "stop_silent"  # timeout, on_timeout stop: end the run (exit code 3)
    STOP_LOST = "stop_lost"      # the controller left without its safe stop: end (exit code 3)
    LOST = "lost"                # the same with on_timeout hold: report, go on
    STOPPED = "stopped"          # the controller left after its final safe command


@dataclass(frozen=True)
class Verdict:
    """The outcome of one received message.

    kind : str
        confirmation: ``paired`` (``first``: newly), ``refused`` (another Ts: the controller
        says why itself), ``foreign`` (another run's), ``malformed``, ``version`` (a version
        mismatch of this run: refuse the run, exit code 2).
        control (:meth:`SimulatorSide.screen_control`): ``take`` (go on to the values),
        ``repeat`` (the answer to a re-sent measurement, applied already: drop), ``foreign``
        (rejected, counted); (:meth:`SimulatorSide.accept_control`): ``apply`` (advance
        holding it, lockstep), ``latest`` (realtime: hold it from now on), ``rejected``
        (``cause``, counted), ``ignored`` (nothing awaited, not counted: the safe stop, or
        before the start / after the end).
    """

    kind: str
    message: str = ""
    first: bool = False
    cause: Cause | None = None
    lost: int = 0


@dataclass
class SimulatorSide:
    """One vehicle's simulator side (module docstring).

    Parameters
    ----------
    control_period : float
        Ts [s].
    output_period : float
        The state grid [s].
    run_token : int
        The run's token (:func:`quad_mpc.stamps.draw_token`).
    lockstep : bool
        False: realtime (controls are applied when they come; nothing is awaited).
    timeout : float
        Wall seconds a control may take before ``on_timeout`` applies.
    on_timeout : {"hold", "stop"}
    resend_period : float
        Wall seconds between re-sends of an awaited measurement (0: never).
    stamp_tolerance_ns : int
        How far past the simulated time a control's stamp may lie.
    vehicle, mismatch, duration, control_readers
        The rest of the :class:`Announcement`.
    """

    control_period: float
    output_period: float
    run_token: int
    lockstep: bool = True
    timeout: float = 10.0
    on_timeout: str = "stop"
    resend_period: float = 0.0
    stamp_tolerance_ns: int = 0
    vehicle: dict = field(default_factory=dict)
    mismatch: dict = field(default_factory=dict)
    duration: float = 0.0
    control_readers: int = 0

    def __post_init__(self) -> None:
        self.ts_ns = period_ns(self.control_period)
        self.state = SimState.AWAIT_CONFIRMATION
        self.controller_node: str | None = None   # fully qualified name of the confirmed one
        self.guard = StampGuard(self.stamp_tolerance_ns)
        self.pairing = Pairing(self.run_token)
        self.control_gaps = SenderGaps()          # commands lost, the controller's and foreign
        self.awaiting_ns: int | None = None
        self.sequence = 0                         # measurements numbered with this token
        self.sent_at: dict[int, float] = {}       # stamp -> wall time the measurement went out
        self.latencies: list[float] = []
        self.resends = 0                          # re-sends of the awaited measurement
        self.resent_at = 0.0                      # wait [s] at the last of them
        self.resent_total = 0
        self.presence_checked = 0.0
        self.applied: tuple[int | None, int | None] = (None, None)   # (stamp, sequence)
        self.repeats = 0
        self.timeouts = 0
        self.controller_stopped = False           # its final safe command arrived
        self.controller_gone = False

    # ------------------------------------------------------------------ handshake
    def announcement(self) -> Announcement:
        return Announcement(
            control_period=self.control_period, output_period=self.output_period,
            mode="lockstep" if self.lockstep else "realtime", vehicle=self.vehicle,
            mismatch=self.mismatch, duration=self.duration, run_token=self.run_token,
            control_readers=self.control_readers if self.lockstep else 0)

    def on_confirmation(self, text: str | bytes) -> Verdict:
        """A message on ``controller_ready``."""
        try:
            conf = Confirmation.from_json(text)
        except VersionMismatch as exc:
            if exc.run_token not in (None, self.run_token):
                return Verdict("foreign", f"ignored a confirmation for another run (token "
                                          f"{exc.run_token}, this run {self.run_token})")
            return Verdict("version", str(exc))
        except ProtocolError as exc:
            return Verdict("malformed", f"ignored a malformed controller confirmation: {exc}")
        if period_ns(conf.control_period) != self.ts_ns:
            return Verdict("refused", f"{conf.node} runs Ts {conf.control_period} s")
        if conf.run_token != self.run_token:
            return Verdict("foreign", f"ignored a confirmation by {conf.node} for another run "
                                      f"(token {conf.run_token}, this run {self.run_token})")
        first = self.controller_node is None
        self.controller_node = conf.node
        self.pairing.pair(conf.run_token)
        return Verdict("paired", f"controller {conf.node} confirmed the configuration",
                       first=first)

    @property
    def confirmed(self) -> bool:
        return self.controller_node is not None

    def start(self) -> None:
        """The run starts (the caller sends the t = 0 measurement next)."""
        self.state = SimState.RUNNING

    # ------------------------------------------------------------------ measurements
    def measurement_sent(self, stamp_ns: int, now: float) -> int:
        """The measurement of ``stamp_ns`` goes out now; returns its sequence number."""
        if len(self.sent_at) > 1000:   # unanswered instants (realtime, silent control)
            self.sent_at.clear()
        self.sent_at[stamp_ns] = now
        self.sequence += 1
        if self.lockstep:
            self.awaiting_ns, self.state = stamp_ns, SimState.AWAITING_CONTROL
        self.resends, self.resent_at, self.presence_checked = 0, 0.0, 0.0
        return self.sequence

    def waited(self, now: float) -> float:
        """Wall seconds the awaited control has taken so far (0 if none is awaited)."""
        if self.awaiting_ns is None:
            return 0.0
        return now - self.sent_at.get(self.awaiting_ns, now)

    def presence_due(self, now: float) -> bool:
        """The caller should look for the controller on the graph now (then report its
        absence with :meth:`controller_absent`)."""
        if self.awaiting_ns is None:
            return False
        waited = self.waited(now)
        if waited >= self.presence_checked + PRESENCE_PERIOD:
            self.presence_checked = waited
            return True
        return False

    def tick(self, now: float) -> Step:
        """Time passes while a control is awaited: re-send, time out or nothing."""
        if self.awaiting_ns is None or self.state is SimState.ENDED:
            return Step.NONE
        waited = self.waited(now)
        if waited > self.timeout and self._resend_had_its_chance(waited):
            self.timeouts += 1
            if self.on_timeout == "stop":
                self.end()
                return Step.STOP_SILENT
            self.awaiting_ns, self.state = None, SimState.RUNNING
            return Step.HOLD
        if not self.resend_period or waited - self.resent_at < self.resend_period:
            return Step.NONE
        self.resends += 1
        self.resent_total += 1
        self.resent_at = waited
        return Step.RESEND

    def _resend_had_its_chance(self, waited: float) -> bool:
        """The timeout may apply: re-sends are off (or not sooner than the timeout), or the
        last one is ``resend_period`` old. A tick delayed past the timeout (the caller was
        starved, e.g. while it worked through a flood) re-sends first instead of giving up."""
        if not 0 < self.resend_period < self.timeout:
            return True
        return self.resends > 0 and waited - self.resent_at >= self.resend_period

    def controller_absent(self) -> Step:
        """The paired controller no longer publishes controls (crashed, killed or stopped)."""
        if self.state in (SimState.AWAIT_CONFIRMATION, SimState.ENDED) or self.controller_gone:
            return Step.NONE
        self.controller_gone = True
        if self.controller_stopped:
            return Step.STOPPED
        if self.lockstep and self.on_timeout == "stop":
            self.end()
            return Step.STOP_LOST
        return Step.LOST

    def end(self) -> None:
        self.awaiting_ns, self.state = None, SimState.ENDED

    # ------------------------------------------------------------------ controls
    def screen_control(self, token: int, stamp_ns: int, sequence: int,
                       frame_id: str) -> Verdict:
        """First look at a well-formed control: who sent it (before its values are read)."""
        if (stamp_ns, sequence) == self.applied and not self.pairing.foreign(token):
            self.repeats += 1     # the answer to a re-sent measurement, applied already
            return Verdict("repeat")
        partner = not self.pairing.foreign(token)
        lost = self.control_gaps.observe(token, sequence, partner)
        if not partner:
            self.guard.reject(Cause.FOREIGN)
            return Verdict("foreign", cause=Cause.FOREIGN, lost=lost)
        self.controller_stopped = frame_id == SAFE_STOP_FRAME
        return Verdict("take", lost=lost)

    def accept_control(self, stamp_ns: int, now: float, sim_t_ns: int = 0,
                       sequence: int | None = None) -> Verdict:
        """A partner's control with valid values: apply it or reject its stamp."""
        if self.lockstep and self.awaiting_ns is None:
            if not self.controller_stopped and self.state is not SimState.AWAIT_CONFIRMATION \
                    and self.state is not SimState.ENDED:
                # nothing is awaited (e.g. a late answer after a timeout, a flood)
                return Verdict("rejected", cause=self.guard.reject(Cause.NOT_AWAITED))
            return Verdict("ignored")
        cause = self.guard.check(stamp_ns, sim_t_ns, awaited_ns=self.awaiting_ns)
        if cause is not None:
            return Verdict("rejected", cause=cause)
        sent = self.sent_at.pop(stamp_ns, None)
        if sent is not None:
            self.latencies.append(now - sent)
        if not self.lockstep:
            return Verdict("latest")
        self.awaiting_ns, self.state = None, SimState.RUNNING
        self.applied = (stamp_ns, sequence)
        return Verdict("apply")

    # ------------------------------------------------------------------ totals
    def summary(self, rejected_controls: int = 0) -> list[str]:
        """The stop summary: stamps, losses, re-sends (and latency, if any control came)."""
        gaps = self.control_gaps
        lines = [f"control stamps: {self.guard.summary()}; control messages lost: "
                 f"{gaps.partner.missing} of the controller's, {gaps.foreign_missing} of "
                 f"foreign senders (sequence gaps; foreign numbers up to "
                 f"{gaps.foreign_numbered}); measurements re-sent: {self.resent_total}, "
                 f"repeated answers dropped: {self.repeats}"]
        if self.latencies:
            lat = sorted(self.latencies)
            n = len(lat)
            median = lat[n // 2] if n % 2 else 0.5 * (lat[n // 2 - 1] + lat[n // 2])
            lines.append(f"control latency over {n} steps: p50 {median * 1e3:.3f} ms, max "
                         f"{lat[-1] * 1e3:.3f} ms; lockstep timeouts: {self.timeouts}; "
                         f"rejected controls: {rejected_controls}")
        return lines
