"""Recorder statistics: missing messages inferred from gaps in a topic's ``header.stamp``.

The recorder hands raw CDR bytes to the writer without deserializing them; the stamp is read
straight from those bytes (:func:`cdr_stamp_ns`).
"""

from __future__ import annotations

import struct

from quad_mpc.stamps import representable

__all__ = ["PERIOD_SAMPLES", "TopicStats", "cdr_stamp_ns", "starts_with_stamp"]

#: Stamp differences used to find a topic's period before gaps are counted.
PERIOD_SAMPLES = 64

#: A stamp this many periods past the previous one is not believed (counted in ``rejected``,
#: not as missing messages): one message stamped at the int32-seconds maximum would otherwise
#: report ~10^11 messages missing. 100,000 periods of a 20 ms topic are 33 min of silence.
FUTURE_PERIODS = 100_000


def starts_with_stamp(cls: type) -> bool:
    """True if the message class starts with a std_msgs/Header or builtin_interfaces/Time,
    i.e. its CDR bytes 4..12 are (sec, nanosec) of a stamp."""
    try:
        fields = list(cls.get_fields_and_field_types().values())
    except AttributeError:
        return False
    return bool(fields) and fields[0] in ("std_msgs/Header", "builtin_interfaces/Time")


def cdr_stamp_ns(data: bytes) -> int | None:
    """The leading stamp of a CDR-serialized message [ns], None if too short.

    Own code because ``rclpy.serialization.deserialize_message`` (and ``mcap_ros2``'s decoder)
    decode the whole message, far more than the two integers needed per received message.
    CDR: a 4-byte encapsulation header (byte 1 = 0x01: little endian), then the first field;
    a leading Header/Time starts with ``int32 sec, uint32 nanosec``.
    """
    if len(data) < 12:
        return None
    fmt = "<iI" if data[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nsec


class TopicStats:
    """Per-topic counters (updated for every received message, read at stop).

    Stamp gaps: the period is the most frequent of the first :data:`PERIOD_SAMPLES` positive
    header.stamp differences (if at least half of them); afterwards every difference of k
    periods counts k - 1 missing messages. A topic whose differences are off that grid (more
    than 5 %) is irregular and not judged. Stamps that are not representable (negative: an
    overflowing stamp wrapped to -2^31 s on the wire) or more than :data:`FUTURE_PERIODS` past
    the previous one are counted in ``rejected`` and left out of the gap count.

    Parameters
    ----------
    name, type_name : str
        Topic and message type.
    has_stamp : bool
        Whether the messages start with a stamp (:func:`starts_with_stamp`).
    """

    __slots__ = ("name", "type_name", "registered", "count", "has_stamp", "last_stamp",
                 "early", "period", "irregular", "missing", "on_grid", "off_grid",
                 "backwards", "rejected", "tick_count", "peak_tick")

    def __init__(self, name: str, type_name: str, has_stamp: bool) -> None:
        self.name, self.type_name, self.has_stamp = name, type_name, has_stamp
        self.registered = False
        self.count = 0
        self.last_stamp: int | None = None
        self.early: list[int] = []          # the first positive differences [ns]
        self.period = 0                     # [ns]; 0 = not known yet
        self.irregular = False
        self.missing = self.on_grid = self.off_grid = self.backwards = self.rejected = 0
        self.tick_count = 0
        self.peak_tick = 0

    def note_stamp(self, data: bytes) -> None:
        """Account for one message's CDR bytes."""
        if self.irregular:
            return
        stamp = cdr_stamp_ns(data)
        if stamp is None:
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

    def gaps(self) -> tuple[int, int] | None:
        """(messages missing, period [ns]) from the stamp gaps; None if not judged."""
        if not self.period and not self.irregular and len(self.early) >= 10:
            self._find_period()
        if self.irregular or not self.period:
            return None
        if self.off_grid > 0.05 * (self.on_grid + self.off_grid):
            return None
        return self.missing, self.period
