"""quad_mpc.bag.stats: missing messages from stamp gaps, the stamp read from raw CDR bytes."""

from __future__ import annotations

import struct

from quad_mpc.bag.stats import PERIOD_SAMPLES, TopicStats, cdr_stamp_ns, starts_with_stamp

NS = 1_000_000_000
PERIOD = 20_000_000  # [ns]


def cdr(stamp_ns: int, little: bool = True) -> bytes:
    """A CDR message starting with a stamp (encapsulation header, sec, nanosec, payload)."""
    fmt = "<iI" if little else ">iI"
    head = b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00"
    return head + struct.pack(fmt, stamp_ns // NS, stamp_ns % NS) + b"\x00" * 8


def feed(stats: TopicStats, stamps) -> TopicStats:
    for stamp in stamps:
        stats.note_stamp(cdr(stamp))
    return stats


def test_cdr_stamp_both_byte_orders_and_short_data():
    assert cdr_stamp_ns(cdr(3 * NS + 7)) == 3 * NS + 7
    assert cdr_stamp_ns(cdr(3 * NS + 7, little=False)) == 3 * NS + 7
    assert cdr_stamp_ns(b"\x00\x01\x00\x00abc") is None


def test_regular_topic_without_gaps():
    stats = feed(TopicStats("/s", "t", True), [k * PERIOD for k in range(200)])
    assert stats.gaps() == (0, PERIOD)


def test_gaps_count_missing_messages_once_the_period_is_known():
    stamps = [k * PERIOD for k in range(200) if k not in (100, 150, 151)]
    stats = feed(TopicStats("/s", "t", True), stamps)
    assert stats.gaps() == (3, PERIOD)


def test_gaps_within_the_first_samples_count_too():
    stamps = [k * PERIOD for k in range(PERIOD_SAMPLES + 10) if k != 5]
    assert feed(TopicStats("/s", "t", True), stamps).gaps() == (1, PERIOD)


def test_short_and_irregular_topics_are_not_judged():
    assert feed(TopicStats("/s", "t", True), [0, PERIOD, 2 * PERIOD]).gaps() is None
    stamps, t = [], 0
    for k in range(200):
        t += PERIOD + (k % 7) * 1_000_000
        stamps.append(t)
    stats = feed(TopicStats("/s", "t", True), stamps)
    assert stats.irregular and stats.gaps() is None


def test_stamps_going_backwards_are_counted_not_judged_as_gaps():
    stamps = [k * PERIOD for k in range(100)] + [0] + [k * PERIOD for k in range(100, 200)]
    stats = feed(TopicStats("/s", "t", True), stamps)
    assert stats.backwards == 1


def test_wrapped_and_absurd_stamps_are_rejected_not_counted_as_gaps():
    """A stamp at the int32-seconds maximum, and one beyond it (wrapped to -2^31 s)."""
    top = (2 ** 31 - 1) * NS
    stamps = [k * PERIOD for k in range(100)] + [top] + [k * PERIOD for k in range(100, 200)]
    wrapped = cdr(0)[:4] + struct.pack("<iI", -2 ** 31, 0) + b"\x00" * 8
    stats = feed(TopicStats("/s", "t", True), stamps)
    stats.note_stamp(wrapped)
    feed(stats, [200 * PERIOD])
    assert stats.gaps() == (0, PERIOD) and stats.rejected == 2 and stats.backwards == 0


def test_starts_with_stamp_from_the_generated_class():
    from geometry_msgs.msg import Point, PoseStamped
    from rosgraph_msgs.msg import Clock

    assert starts_with_stamp(PoseStamped)
    assert not starts_with_stamp(Point)
    assert starts_with_stamp(Clock)       # its first field is a builtin_interfaces/Time
    assert not starts_with_stamp(int)
