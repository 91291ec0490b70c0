"""Recorder statistics: missing messages inferred from gaps in a topic's ``header.stamp``.

The recorder hands raw CDR bytes to the writer without deserializing them; the stamp (and the
run token of the messages that carry one) is read straight from those bytes
(:func:`quad_mpc.cdr.cdr_stamp_ns`, :func:`quad_mpc.cdr.cdr_run_token`).

Gaps are counted per run token (``run_token`` after the header of QuadState, Measurement,
ControlInput): a foreign publisher or a replayed earlier run on the topic is a stream of its
own, so its stamps make no gaps in the run's (before, one foreign message stamped 10 s ahead
reported 500 measurements missing).
"""

from __future__ import annotations

from quad_mpc.cdr import cdr_run_token, cdr_stamp_ns
from quad_mpc.stamps import representable

__all__ = ["INTERLEAVED_MIN", "PERIOD_SAMPLES", "TopicStats", "carries_run_token",
           "starts_with_stamp"]

#: Stamp differences used to find a topic's period before gaps are counted.
PERIOD_SAMPLES = 64

#: A stamp this many periods past the previous one is not believed (counted in ``rejected``,
#: not as missing messages): one message stamped at the int32-seconds maximum would otherwise
#: report ~10^11 messages missing. 100,000 periods of a 20 ms topic are 33 min of silence.
FUTURE_PERIODS = 100_000

#: Stamps going back at least this often (and in over 1 % of the messages) mark a topic as
#: several interleaved time lines, whose gaps are not judged (a single run's stamps go back
#: only where it restarts).
INTERLEAVED_MIN = 3


def starts_with_stamp(cls: type) -> bool:
    """True if the message class starts with a std_msgs/Header or builtin_interfaces/Time,
    i.e. its CDR bytes 4..12 are (sec, nanosec) of a stamp."""
    try:
        fields = list(cls.get_fields_and_field_types().values())
    except AttributeError:
        return False
    return bool(fields) and fields[0] in ("std_msgs/Header", "builtin_interfaces/Time")


def carries_run_token(cls: type) -> bool:
    """True if the message class is ``std_msgs/Header header`` then ``uint64 run_token`` (the
    project's QuadState, Measurement, ControlInput)."""
    try:
        fields = list(cls.get_fields_and_field_types().items())
    except AttributeError:
        return False
    return fields[:2] == [("header", "std_msgs/Header"), ("run_token", "uint64")]


class _Stream:
    """Stamp-gap counters of one stream (one run token of one topic)."""

    __slots__ = ("count", "last_stamp", "early", "period", "irregular", "missing", "on_grid",
                 "off_grid", "backwards", "rejected")

    def __init__(self) -> None:
        self.count = 0
        self.last_stamp: int | None = None
        self.early: list[int] = []          # the first positive differences [ns]
        self.period = 0                     # [ns]; 0 = not known yet
        self.irregular = False
        self.missing = self.on_grid = self.off_grid = self.backwards = self.rejected = 0

    def note(self, stamp: int) -> None:
        self.count += 1
        if self.irregular:
            return
        if not representable(stamp) or (self.period and self.last_stamp is not None and
                                        stamp - self.last_stamp > FUTURE_PERIODS * self.period):
            self.rejected += 1
            return
        last, self.last_stamp = self.last_stamp, stamp
        if last is None:
            return
        diff = stamp - last
        if diff <= 0:
            self.backwards += 1
        elif self.period:
            self._count(diff)
        else:
            self.early.append(diff)
            if len(self.early) >= PERIOD_SAMPLES:
                self._find_period()

    def _find_period(self) -> None:
        counts: dict[int, int] = {}
        for diff in self.early:
            counts[diff] = counts.get(diff, 0) + 1
        period, n = max(counts.items(), key=lambda kv: (kv[1], -kv[0]))
        if n < len(self.early) / 2:
            self.irregular = True
        else:
            self.period = period
            for diff in self.early:
                self._count(diff)
        self.early = []

    def _count(self, diff: int) -> None:
        k = round(diff / self.period)
        if k >= 1 and abs(diff - k * self.period) <= 0.01 * self.period:
            self.on_grid += 1
            self.missing += k - 1
        else:
            self.off_grid += 1

    @property
    def interleaved(self) -> bool:
        """The stamps go back often: several time lines arrive interleaved on one topic (two
        simulators' ``/clock``, which carries no run token), so stamp gaps mean nothing."""
        return self.backwards >= INTERLEAVED_MIN and self.backwards > 0.01 * self.count

    def gaps(self) -> tuple[int, int] | None:
        if not self.period and not self.irregular and len(self.early) >= 10:
            self._find_period()
        if self.irregular or not self.period or self.interleaved:
            return None
        if self.off_grid > 0.05 * (self.on_grid + self.off_grid):
            return None
        return self.missing, self.period


class TopicStats:
    """Per-topic counters (updated for every received message, read at stop).

    Stamp gaps, per run token (one stream without tokens for the other types): the period is
    the most frequent of the first :data:`PERIOD_SAMPLES` positive header.stamp differences
    (if at least half of them); afterwards every difference of k periods counts k - 1 missing
    messages. A stream whose differences are off that grid (more than 5 %) is irregular and
    not judged, nor one whose stamps go back often (:attr:`interleaved`: two simulators'
    ``/clock``). Stamps that are not representable (negative: an overflowing stamp wrapped to
    -2^31 s on the wire) or more than :data:`FUTURE_PERIODS` past the previous one are counted
    in ``rejected`` and left out of the gap count.

    The run's stream is that of :attr:`run_tokens` (the tokens announced on the vehicle's
    ``run_config``, set by the recorder) with the most messages, else the stream with the
    most messages. The gap figures (:meth:`gaps`, ``missing``, ``rejected``, ...) are the
    run's stream's; the others' messages are counted in :attr:`foreign`, not in the gaps.

    Parameters
    ----------
    name, type_name : str
        Topic and message type.
    has_stamp : bool
        Whether the messages start with a stamp (:func:`starts_with_stamp`).
    has_token : bool
        Whether a ``run_token`` follows the header (:func:`carries_run_token`).
    """

    __slots__ = ("name", "type_name", "registered", "count", "has_stamp", "has_token",
                 "streams", "run_tokens", "tick_count", "peak_tick", "last_by_token", "repeats")

    #: Run tokens whose last message is kept for :meth:`repeated` (the oldest dropped beyond).
    MAX_TOKENS = 64

    def __init__(self, name: str, type_name: str, has_stamp: bool,
                 has_token: bool = False) -> None:
        self.name, self.type_name, self.has_stamp = name, type_name, has_stamp
        self.has_token = has_token
        self.registered = False
        self.count = 0
        self.streams: dict[int | None, _Stream] = {}
        self.run_tokens: set[int] = set()
        self.tick_count = 0
        self.peak_tick = 0
        self.last_by_token: dict[int | None, bytes] = {}
        self.repeats = 0

    def repeated(self, data: bytes) -> bool:
        """True (and counted in ``repeats``) if ``data`` equals, byte for byte, the last
        message of the same run token on this topic: a lockstep simulator's re-sent
        measurement, or the controller's repeated answer to it (sim_node ``resend_period``),
        which the recorder records once. Only for topics that carry a run token: their
        messages carry a stamp and, for measurements and commands, a sequence number, so two
        different samples never have the same bytes."""
        if not self.has_token:
            return False
        token = cdr_run_token(data)
        if self.last_by_token.get(token) == data:
            self.repeats += 1
            return True
        if token not in self.last_by_token and len(self.last_by_token) >= self.MAX_TOKENS:
            self.last_by_token.pop(next(iter(self.last_by_token)))
        self.last_by_token[token] = data
        return False

    def note_stamp(self, data: bytes) -> None:
        """Account for one message's CDR bytes."""
        stamp = cdr_stamp_ns(data)
        if stamp is None:
            return
        token = cdr_run_token(data) if self.has_token else None
        stream = self.streams.get(token)
        if stream is None:
            stream = self.streams[token] = _Stream()
        stream.note(stamp)

    @property
    def run_token(self) -> int | None:
        """Token of the run's stream (None: the topic carries none, or nothing arrived)."""
        if not self.streams:
            return None
        announced = [t for t in self.streams if t in self.run_tokens]
        return max(announced or self.streams, key=lambda t: self.streams[t].count)

    def _run(self) -> _Stream:
        return self.streams.get(self.run_token) or _Stream()

    @property
    def foreign(self) -> int:
        """Messages of the other run tokens (foreign publishers, replayed runs)."""
        run = self.run_token
        return sum(s.count for t, s in self.streams.items() if t != run)

    @property
    def foreign_tokens(self) -> int:
        """How many other run tokens came."""
        return max(0, len(self.streams) - 1)

    missing = property(lambda self: self._run().missing, doc="the run's messages missing")
    rejected = property(lambda self: self._run().rejected, doc="the run's unbelievable stamps")
    backwards = property(lambda self: self._run().backwards, doc="the run's stamps not rising")
    irregular = property(lambda self: self._run().irregular, doc="the run's stamps off a grid")
    interleaved = property(lambda self: self._run().interleaved,
                           doc="several time lines interleave (stamps going back often)")
    period = property(lambda self: self._run().period, doc="the run's period [ns], 0: unknown")

    def gaps(self) -> tuple[int, int] | None:
        """(messages missing, period [ns]) of the run's stream; None if not judged."""
        return self._run().gaps()
