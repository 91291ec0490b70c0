"""quad_mpc.bag.stats: missing messages from stamp gaps, the stamp read from raw CDR bytes."""

from __future__ import annotations

import struct

from quad_mpc.bag.stats import PERIOD_SAMPLES, TopicStats, carries_run_token, starts_with_stamp
from quad_mpc.cdr import cdr_run_token, cdr_stamp_ns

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


def test_two_interleaved_clocks_are_not_reported_as_missing_messages():
    """Two vehicles flown by hand in /uav1 and /uav2: both sim_nodes publish the global
    /clock (10 ms grid), one started 3.6 s after the other; the recorder of each gets both."""
    first = [k * 10_000_000 for k in range(2000)]
    second = [k * 10_000_000 for k in range(1640)]
    stamps = first[:360] + [s for pair in zip(first[360:], second) for s in pair]
    stats = feed(TopicStats("/clock", "rosgraph_msgs/msg/Clock", True), stamps)
    assert stats.interleaved and stats.backwards > 1000
    assert stats.gaps() is None
    one = feed(TopicStats("/clock", "rosgraph_msgs/msg/Clock", True), first)
    assert not one.interleaved and one.gaps() == (0, 10_000_000)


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


# ------------------------------------------------------------------ run tokens
RUN, FOREIGN, EARLIER = 0x1234_5678_9ABC_DEF0, 77, 2 ** 64 - 3


def state_cdr(stamp_ns: int, token: int, frame_id: str = "world_ned") -> bytes:
    """A QuadState as rclpy serializes it (the recorder's raw bytes)."""
    from rclpy.serialization import serialize_message

    from quad_mpc.ros import conversions as cv

    msg = cv.state_to_msg([0.0] * 12, stamp_ns, run_token=token)
    msg.header.frame_id = frame_id
    return serialize_message(msg)


def test_run_token_read_from_the_cdr_bytes_of_every_tokened_type():
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from quad_mpc.ros import conversions as cv
    from quad_msgs.msg import ControlInput, Measurement, QuadState

    for frame in ("", "w", "world_ned", "a_longer_frame_id"):   # every alignment padding
        assert cdr_run_token(state_cdr(5 * PERIOD, RUN, frame)) == RUN
    meas = cv.measurement_to_msg([0, 1, 2], [1.0, 2.0, 3.0], PERIOD, run_token=EARLIER)
    assert cdr_run_token(serialize_message(meas)) == EARLIER
    control = cv.control_to_msg([1.0, 0.0, 0.0, 0.0], PERIOD, 2 * PERIOD, run_token=FOREIGN,
                                sequence=9)
    assert cdr_run_token(serialize_message(control)) == FOREIGN
    assert all(carries_run_token(c) for c in (QuadState, Measurement, ControlInput))
    assert not carries_run_token(Odometry)
    assert cdr_run_token(state_cdr(0, RUN)[:20]) is None


def tokened(stamps_tokens) -> TopicStats:
    stats = TopicStats("/quad/state", "quad_msgs/msg/QuadState", True, has_token=True)
    for stamp, token in stamps_tokens:
        stats.note_stamp(state_cdr(stamp, token))
    return stats


def test_foreign_publishers_and_replayed_runs_make_no_gaps_in_the_runs_stream():
    """Before, a foreign publisher 10 s ahead of the run, or an earlier run replayed from 0,
    counted hundreds of the run's messages missing; now each token is its own stream."""
    run = [(k * PERIOD, RUN) for k in range(300)]
    mixed = list(run)
    for k in range(0, 300, 10):                 # a foreign publisher 10 s ahead, every 10th
        mixed.insert(k + k // 10, (10 * NS + k * PERIOD, FOREIGN))
    mixed += [(k * PERIOD, EARLIER) for k in range(0, 200, 2)]   # an earlier run, every 2nd
    stats = tokened(mixed)
    assert stats.gaps() == (0, PERIOD) and stats.backwards == 0
    assert stats.run_token == RUN
    assert stats.foreign == 30 + 100 and stats.foreign_tokens == 2
    # the same messages judged as one stream: what the recorder reported before
    old = TopicStats("/quad/state", "quad_msgs/msg/QuadState", True)
    for stamp, token in mixed:
        old.note_stamp(state_cdr(stamp, token))
    assert old.gaps() is None or old.gaps()[0] > 0 or old.backwards > 0


def test_the_announced_token_is_the_runs_even_when_outnumbered():
    stats = tokened([(k * PERIOD, RUN) for k in range(100) if k != 50]
                    + [(k * PERIOD, FOREIGN) for k in range(500)])
    assert stats.run_token == FOREIGN and stats.gaps() == (0, PERIOD)   # nothing announced
    stats.run_tokens = {RUN}
    assert stats.run_token == RUN and stats.gaps() == (1, PERIOD) and stats.foreign == 500


def test_a_resent_message_is_recognised_per_run_token_and_only_byte_for_byte():
    from quad_mpc.ros import conversions as cv

    stats = TopicStats("/quad/measurement", "quad_msgs/msg/Measurement", True, has_token=True)
    first = cv.measurement_to_cdr(bytes((0, 1, 2)), [1.0, 2.0, 3.0], PERIOD, RUN, 1)
    foreign = cv.measurement_to_cdr(bytes((0, 1, 2)), [9.0, 9.0, 9.0], PERIOD, FOREIGN, 7)
    same_stamp_new_number = cv.measurement_to_cdr(bytes((0, 1, 2)), [1.0, 2.0, 3.0], PERIOD,
                                                  RUN, 2)
    seen = [stats.repeated(m) for m in (first, foreign, first, same_stamp_new_number, first)]
    assert seen == [False, False, True, False, False] and stats.repeats == 1
    untokened = TopicStats("/quad/odom", "nav_msgs/msg/Odometry", True)
    assert not untokened.repeated(first) and not untokened.repeated(first)
