"""Time integrity of received messages: which stamps a node may accept.

A node that consumes stamped data (``mpc_node``: measurements, states, references;
``sim_node``: controls) keeps one :class:`StampGuard` per input and asks it about every
well-formed message before the message reaches the estimator, the plant or any statistics:

out_of_range
    The stamp is negative, or the stamp plus the node's ``margin_ns`` (how far past a stamp the
    node stamps its own answers, e.g. ``valid_until`` = stamp + Ts and the predicted path up to
    stamp + N Ts) does not fit a ``builtin_interfaces/Time`` (int32 seconds): answering it would
    need a stamp past 2^31 - 1 s.
duplicate
    The stamp equals the last accepted one.
out_of_order
    The stamp is older than the last accepted one.
stale
    The node's clock is known and the stamp is older than ``now - max_age``.
future
    The stamp lies more than ``tolerance_ns`` beyond the node's clock (when known) or, with
    ``step_limit_ns``, more than that beyond the last accepted stamp (lockstep: the next
    measurement of a run is one control period later, never seconds).
not_awaited
    Lockstep simulator: the stamp is not the control instant being waited for (the caller passes
    ``awaited_ns``).

The rules are checked in that order; the first that applies is the verdict. Accepting a stamp
makes it the new "last accepted". Who sent the message is checked in front of these rules
(:class:`Pairing`, ``foreign``): :meth:`StampGuard.check` takes that verdict and counts it like
any other cause.

Pairing (one controller per vehicle): rclpy hands a callback no publisher identity, so the start
handshake agrees on a *run token* instead. The simulator draws a random 64-bit token per run
(:func:`draw_token`: from the operating system, never from the scenario seed, so the run's numbers
stay those of the seed) and announces it in its run configuration; the controller confirms it;
every measurement, state and control carries it. Token 0 means "no token": a source outside the
handshake (a third-party node, a bag recorded before tokens existed).

- A node that is paired (the simulator once a controller confirmed its token, the controller once
  it confirmed a run) accepts exactly that token; anything else, 0 included, is ``foreign``.
- An unpaired simulator (realtime, no controller confirmed) accepts its own token and 0.
- An unpaired controller (no run announced: fed by a third-party source, ``replay --regression``
  or ``ros2 bag play``) accepts any token.

So a replayed earlier run (its old token) or a controller paired with another simulator is
rejected wherever a pairing exists, and sources that know nothing of tokens still work where no
pairing can exist. The token is not an authentication: a sender that copies it is not foreign.

Losses are counted from a per-token sequence number that controls and measurements carry
(:class:`SequenceGaps`, per sender :class:`SenderGaps`); a measurement's stamp grid counts the
partner's losses too.

Lockstep re-send: a simulator that has waited ``resend_period`` for the control of a
measurement publishes that measurement again, same stamp and number (a flood on the topic may
have pushed it out of the controller's queue); a controller that already answered it sends the
same answer again, and the repeated answer is no loss and no rejection for the simulator.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from enum import Enum

__all__ = ["Cause", "MAX_REVISION_KEY", "MAX_STAMP_NS", "NO_TOKEN", "Pairing", "SenderGaps",
           "SequenceGaps", "StampGuard", "clip", "draw_token", "representable", "revision_key"]

#: The run token of a message from outside the start handshake.
NO_TOKEN = 0

#: The largest stamp a builtin_interfaces/Time can hold: int32 seconds, nanoseconds < 1e9.
MAX_STAMP_NS = (2 ** 31 - 1) * 1_000_000_000 + 999_999_999

#: Longest log line a node writes about a rejected message [characters].
LOG_LIMIT = 1000


class Cause(str, Enum):
    """Why a stamp was rejected (the value is the counter's name)."""

    FOREIGN = "foreign"
    OUT_OF_RANGE = "out_of_range"
    DUPLICATE = "duplicate"
    OUT_OF_ORDER = "out_of_order"
    STALE = "stale"
    FUTURE = "future"
    NOT_AWAITED = "not_awaited"


def representable(stamp_ns: int) -> bool:
    """True if ``stamp_ns`` fits a builtin_interfaces/Time (0 <= stamp <= MAX_STAMP_NS)."""
    return 0 <= stamp_ns <= MAX_STAMP_NS


def revision_key(stamp_ns: int, revision: int) -> int:
    """One ordered integer for (stamp, uint32 revision): later stamp first, then revision."""
    return (int(stamp_ns) << 32) | (int(revision) & 0xFFFFFFFF)


#: The largest :func:`revision_key` of a representable stamp.
MAX_REVISION_KEY = revision_key(MAX_STAMP_NS, 0xFFFFFFFF)


def clip(text: str, limit: int = LOG_LIMIT) -> str:
    """``text`` cut to at most ``limit`` characters, saying how much was left out."""
    if len(text) <= limit:
        return text
    tail = f"... ({len(text) - limit} more characters)"
    return text[:max(0, limit - len(tail))] + tail


@dataclass
class StampGuard:
    """Accept-or-reject rules for the stamps of one input, with per-cause counters.

    Parameters
    ----------
    tolerance_ns : int
        How far [ns] a stamp may lie beyond the node's clock (``now_ns``).
    max_age_ns : int or None
        Stamps older than ``now_ns - max_age_ns`` are stale; None: never stale (lockstep, where
        simulated time is not the node's wall clock).
    step_limit_ns : int or None
        How far [ns] a stamp may lie beyond the last accepted one; None: no limit.
    margin_ns : int
        How far past an accepted stamp the node stamps its answers [ns] (out_of_range rule).
    grid_ns : int or None
        The input's stamp grid [ns] (lockstep measurements: Ts): an accepted stamp k grid steps
        after the previous one means k - 1 samples never arrived; they are added to ``missing``
        (samples a full queue dropped without a middleware event). None: not counted.
    max_ns : int
        The largest acceptable stamp (default: :data:`MAX_STAMP_NS`); a guard over another
        ordered key (e.g. stamp and revision, :func:`revision_key`) sets its own.
    """

    tolerance_ns: int
    max_age_ns: int | None = None
    step_limit_ns: int | None = None
    margin_ns: int = 0
    grid_ns: int | None = None
    max_ns: int = MAX_STAMP_NS
    last_ns: int | None = None
    accepted: int = 0
    missing: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {c.value: 0 for c in Cause})

    def check(self, stamp_ns: int, now_ns: int | None = None, *,
              awaited_ns: int | None = None, foreign: bool = False) -> Cause | None:
        """The verdict on one stamp: None = accepted (and remembered), else the cause (counted).

        Parameters
        ----------
        stamp_ns : int
            The message's stamp [ns].
        now_ns : int, optional
            The node's clock [ns]; None when it has none that relates to the stamps.
        awaited_ns : int, optional
            The only stamp acceptable now (lockstep simulator), if any.
        foreign : bool
            The message comes from a sender the node is not paired with.
        """
        cause = self._cause(int(stamp_ns), now_ns, awaited_ns, foreign)
        if cause is None:
            step = int(stamp_ns) - (self.last_ns if self.last_ns is not None else 0)
            if self.grid_ns and self.last_ns is not None and step % self.grid_ns == 0:
                self.missing += step // self.grid_ns - 1
            self.last_ns = int(stamp_ns)
            self.accepted += 1
        else:
            self.counts[cause.value] += 1
        return cause

    def _cause(self, stamp: int, now: int | None, awaited: int | None,
               foreign: bool) -> Cause | None:
        if foreign:
            return Cause.FOREIGN
        if stamp < 0 or stamp + self.margin_ns > self.max_ns:
            return Cause.OUT_OF_RANGE
        last = self.last_ns
        if last is not None and stamp == last:
            return Cause.DUPLICATE
        if last is not None and stamp < last:
            return Cause.OUT_OF_ORDER
        if now is not None and self.max_age_ns is not None and stamp < now - self.max_age_ns:
            return Cause.STALE
        if now is not None and stamp > now + self.tolerance_ns:
            return Cause.FUTURE
        if last is not None and self.step_limit_ns is not None \
                and stamp > last + self.step_limit_ns:
            return Cause.FUTURE
        if awaited is not None and stamp != awaited:
            return Cause.NOT_AWAITED
        return None

    def reject(self, cause: Cause) -> Cause:
        """Count a rejection decided by the caller (e.g. nothing is awaited at all)."""
        self.counts[cause.value] += 1
        return cause

    @property
    def rejected(self) -> int:
        """Messages rejected so far (all causes)."""
        return sum(self.counts.values())

    def summary(self) -> str:
        """One line for a stop summary: accepted and the non-zero causes."""
        causes = ", ".join(f"{k} {v}" for k, v in self.counts.items() if v) or "none rejected"
        gaps = f"; {self.missing} missing (stamp gaps)" if self.missing else ""
        return f"{self.accepted} accepted; {causes}{gaps}"


def draw_token() -> int:
    """A fresh run token: 64 random bits from the operating system (never 0, never seeded)."""
    return secrets.randbits(64) or 1


@dataclass
class Pairing:
    """Which run tokens one node accepts (module docstring: "Pairing").

    Attributes
    ----------
    token : int
        The run's token: the simulator's own (drawn at start), the controller's once it
        confirmed a run; :data:`NO_TOKEN` while a controller has none.
    paired : bool
        The other side confirmed ``token`` (simulator) / this node confirmed it (controller).
    """

    token: int = NO_TOKEN
    paired: bool = False

    def pair(self, token: int) -> None:
        """Accept exactly ``token`` from now on."""
        self.token, self.paired = int(token), True

    def foreign(self, token: int) -> bool:
        """True if a message carrying ``token`` is not from this node's partner."""
        if self.paired:
            return int(token) != self.token
        return self.token != NO_TOKEN and int(token) not in (NO_TOKEN, self.token)


@dataclass
class SequenceGaps:
    """Samples lost on a stream numbered 1, 2, 3, ... (per run token), counted from the gaps.

    A number not above the last one seen (a replay with a copied token, a restarted sender) is
    no loss and changes nothing; one k above it means k - 1 samples never arrived.
    """

    last: int = 0
    missing: int = 0

    def observe(self, sequence: int) -> int:
        """Take one received number; returns how many samples before it were lost."""
        gap = max(0, int(sequence) - self.last - 1)
        self.missing += gap
        self.last = max(self.last, int(sequence))
        return gap


@dataclass
class SenderGaps:
    """Samples lost on one topic, per sender, from the gaps in each sender's numbers.

    The partner's stream (``partner`` token) and every foreign token are followed apart; a
    sender first seen at number n lost the n - 1 before it (numbers start at 1: a keep-last
    queue that a flood overflows drops the oldest). At most ``max_senders`` foreign tokens are
    followed (the oldest is forgotten beyond, so a flood of fresh tokens costs bounded memory).
    """

    max_senders: int = 64
    partner: SequenceGaps = field(default_factory=SequenceGaps)
    foreign: dict[int, SequenceGaps] = field(default_factory=dict)

    def observe(self, token: int, sequence: int, is_partner: bool) -> int:
        """Take one received (token, number); returns how many of that sender's samples
        before it were lost."""
        if is_partner:
            return self.partner.observe(sequence)
        gaps = self.foreign.get(int(token))
        if gaps is None:
            if len(self.foreign) >= self.max_senders:
                self.foreign.pop(next(iter(self.foreign)))
            gaps = self.foreign[int(token)] = SequenceGaps()
        return gaps.observe(sequence)

    @property
    def foreign_missing(self) -> int:
        return sum(g.missing for g in self.foreign.values())

    @property
    def foreign_numbered(self) -> int:
        """How many samples the foreign senders numbered up to the last one that arrived
        (the sum of their highest numbers): each of them arrived or is in ``foreign_missing``.
        Samples after a sender's last arrival are unknown (still in flight when the node
        stopped, or dropped at a flood's very end)."""
        return sum(g.last for g in self.foreign.values())
