"""The controller side of the lockstep protocol: a state machine fed events, returning verdicts.

No clock, no transport: the caller (``mpc_node``, ``closed_loop``) publishes what it is told to.
docs/protocol.md specifies the rules; the states:

UNANNOUNCED
    No run announced: measurements of any token are taken (a third-party source,
    ``replay --regression``, ``ros2 bag play``); commands carry token 0.
AGREED
    An announcement this controller agrees with is held; the confirmation goes out once the
    caller's conditions hold (a reference, the announced ``control_readers`` matched).
CONFIRMED
    Paired with the announced token: only its measurements are taken, every command carries
    it and a sequence number 1, 2, ...; a re-sent measurement is answered with the same
    command.
REFUSED
    The announcement disagrees with this controller (period, vehicle, protocol version): the
    run is refused (``mpc_node`` exits with code 2).

Example
-------
>>> from quad_mpc.lockstep import Announcement, ControllerSide
>>> ctl = ControllerSide(0.02, vehicle={"mass": 1.0})
>>> a = Announcement(0.02, 0.01, "lockstep", {"mass": 1.0}, run_token=9, control_readers=1)
>>> ctl.on_announcement(a.to_json()).kind
'agreed'
>>> ctl.confirmation("/mpc_node", have_reference=True, readers=1).run_token
9
>>> ctl.screen_input(9, 0, 1).kind, ctl.next_command(0)
('take', (9, 1))
>>> ctl.sent(0, b"cmd"); ctl.screen_input(9, 0, 1).kind, ctl.answer_again(0)
('resent', b'cmd')
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from quad_mpc.lockstep.messages import (Announcement, Confirmation, ProtocolError,
                                        VersionMismatch, period_ns)
from quad_mpc.stamps import Pairing, SenderGaps

__all__ = ["ControllerSide", "ControllerState", "Decision"]


class ControllerState(str, Enum):
    UNANNOUNCED = "unannounced"
    AGREED = "agreed"
    CONFIRMED = "confirmed"
    REFUSED = "refused"


@dataclass(frozen=True)
class Decision:
    """The outcome of one received message.

    kind : str
        announcement: ``agreed`` (``mismatch``: the deliberate plant mismatch announced),
        ``refused`` (``message`` names every disagreeing value: exit code 2), ``other_run``
        (another token once confirmed: ignored), ``again`` (the confirmed run's, again),
        ``malformed`` (ignored, counted as a rejected input).
        input (:meth:`ControllerSide.screen_input`): ``take`` (go on to the stamp rules),
        ``resent`` (the last measurement again: answer with :meth:`ControllerSide.answer_again`,
        do not estimate), ``foreign`` (not the partner's: reject, count).
    """

    kind: str
    message: str = ""
    mismatch: dict = field(default_factory=dict)
    lost: int = 0


class ControllerSide:
    """One controller's side of the protocol (module docstring).

    Parameters
    ----------
    control_period : float
        The controller's Ts [s].
    vehicle : dict
        The controller's nominal vehicle parameters (announced values must equal them).
    """

    def __init__(self, control_period: float, vehicle: dict | None = None) -> None:
        self.control_period = float(control_period)
        self.ts_ns = period_ns(control_period)
        self.vehicle = dict(vehicle or {})
        self.state = ControllerState.UNANNOUNCED
        self.announcement: Announcement | None = None
        self.pairing = Pairing()         # any token until a run is confirmed
        self.sequence = 0                # commands numbered with the current token
        self.input_gaps = SenderGaps()   # inputs lost, per sender (sequence gaps)
        self.seen: tuple[int | None, int] = (None, 0)   # (stamp, sequence) last taken
        self.last_command: tuple[int | None, bytes] = (None, b"")   # (stamp, bytes) sent
        self.repeats = 0                 # re-sent measurements seen

    @property
    def confirmed(self) -> bool:
        return self.state is ControllerState.CONFIRMED

    # ------------------------------------------------------------------ handshake
    def on_announcement(self, text: str | bytes) -> Decision:
        """A message on ``run_config``."""
        try:
            run = Announcement.from_json(text)
        except VersionMismatch as exc:
            if self.confirmed and exc.run_token != self.pairing.token:
                return Decision("other_run", self._other_run(exc.run_token))
            self.state = ControllerState.REFUSED
            return Decision("refused", f"refusing the run: {exc}")
        except ProtocolError as exc:
            return Decision("malformed", str(exc))
        if self.confirmed:
            if run.run_token != self.pairing.token:
                return Decision("other_run", self._other_run(run.run_token))
            return Decision("again")
        problems = []
        if run.control_period_ns != self.ts_ns:
            problems.append(f"control period: simulator {run.control_period} s, controller "
                            f"mpc.Ts {self.control_period} s")
        for key, own in self.vehicle.items():
            if key in run.vehicle and run.vehicle[key] != own:
                problems.append(f"vehicle.{key}: simulator {run.vehicle[key]}, controller {own}")
        if problems:
            self.state = ControllerState.REFUSED
            return Decision("refused", "configuration mismatch with the simulator, refusing the "
                            "run: " + "; ".join(problems) + " (set the same values on both "
                            "nodes, e.g. with one --params-file; a deliberate model mismatch is "
                            "plant.mismatch on sim_node)")
        self.announcement, self.state = run, ControllerState.AGREED
        return Decision("agreed", mismatch=dict(run.mismatch))

    def _other_run(self, token) -> str:
        return (f"ignored the run configuration of another run (token {token}; paired with "
                f"{self.pairing.token})")

    def confirmation(self, node: str, have_reference: bool, readers: int,
                     without_reference: bool = False) -> Confirmation | None:
        """The confirmation to publish now, if the conditions hold (once; None otherwise).

        Parameters
        ----------
        node : str
            This controller's fully qualified node name.
        have_reference : bool
            A reference is held (the run starts on it).
        readers : int
            Readers the control publisher is matched with now.
        without_reference : bool
            Confirm without a reference (``start_without_reference``).
        """
        if self.state is not ControllerState.AGREED:
            return None
        if not (have_reference or without_reference):
            return None
        if readers < self.announcement.control_readers:
            return None   # a reader of the commands (a recorder) is not matched yet
        self.pairing.pair(self.announcement.run_token)
        self.sequence = 0
        self.state = ControllerState.CONFIRMED
        return Confirmation(node, self.control_period, self.pairing.token)

    # ------------------------------------------------------------------ inputs and commands
    def screen_input(self, token: int, stamp_ns: int, sequence: int) -> Decision:
        """First look at a well-formed measurement (``sequence`` 0: not numbered, a state)."""
        partner = not self.pairing.foreign(token)
        if partner and sequence and (stamp_ns, sequence) == self.seen:
            self.repeats += 1
            return Decision("resent")
        lost = self.input_gaps.observe(token, sequence, partner) if sequence else 0
        if not partner:
            return Decision("foreign", lost=lost)
        self.seen = (stamp_ns, sequence)
        return Decision("take", lost=lost)

    def next_command(self, stamp_ns: int) -> tuple[int, int]:
        """(token, sequence number) of the command answering ``stamp_ns``."""
        self.sequence += 1
        return self.pairing.token, self.sequence

    def sent(self, stamp_ns: int, data: bytes) -> None:
        """The command answering ``stamp_ns`` went out as ``data`` (kept for a re-send)."""
        self.last_command = (stamp_ns, data)

    def answer_again(self, stamp_ns: int) -> bytes | None:
        """The command to send again for a re-sent measurement (None: not answered yet, the
        pending answer will be)."""
        answered, data = self.last_command
        return data if answered == stamp_ns else None
