"""quad_mpc.stamps: the time-integrity rules every consuming node applies."""

from __future__ import annotations

import pytest

from quad_mpc.stamps import (MAX_REVISION_KEY, MAX_STAMP_NS, NO_TOKEN, Cause, Pairing,
                             SenderGaps, SequenceGaps, StampGuard, clip, draw_token, representable,
                             revision_key)

TS = 20_000_000
S = 1_000_000_000


def lockstep_guard() -> StampGuard:
    return StampGuard(S, step_limit_ns=S, margin_ns=11 * TS)


def test_a_regular_sequence_is_accepted():
    g = lockstep_guard()
    assert all(g.check(k * TS) is None for k in range(100))
    assert g.accepted == 100 and g.rejected == 0 and g.last_ns == 99 * TS


@pytest.mark.parametrize("stamp, cause", [
    (5 * TS, Cause.DUPLICATE), (4 * TS, Cause.OUT_OF_ORDER), (0, Cause.OUT_OF_ORDER),
    (5 * TS + S + 1, Cause.FUTURE), (-1, Cause.OUT_OF_RANGE),
    (MAX_STAMP_NS, Cause.OUT_OF_RANGE), (MAX_STAMP_NS - 11 * TS + 1, Cause.OUT_OF_RANGE),
    (2 ** 63, Cause.OUT_OF_RANGE)])
def test_each_cause_is_rejected_counted_and_forgotten(stamp, cause):
    g = lockstep_guard()
    for k in range(6):
        g.check(k * TS)
    assert g.check(stamp) is cause
    assert g.counts[cause.value] == 1 and g.rejected == 1
    assert g.last_ns == 5 * TS            # a rejected stamp does not move the guard
    assert g.check(6 * TS) is None        # the next regular one still passes


def test_step_limit_is_inclusive():
    g = lockstep_guard()
    g.check(0)
    assert g.check(S) is None
    assert g.check(2 * S + 1) is Cause.FUTURE


def test_clock_rules_stale_and_future():
    now = 100 * S
    g = StampGuard(S // 2, max_age_ns=S // 5)
    assert g.check(now - S // 5, now) is None
    g = StampGuard(S // 2, max_age_ns=S // 5)
    assert g.check(now - S // 5 - 1, now) is Cause.STALE
    assert g.check(now + S // 2 + 1, now) is Cause.FUTURE
    assert g.check(now + S // 2, now) is None
    g = StampGuard(S // 2)                # no age limit (lockstep): old stamps are not stale
    assert g.check(0, now) is None


def test_awaited_and_foreign():
    g = StampGuard(S)
    assert g.check(TS, 0, awaited_ns=2 * TS) is Cause.NOT_AWAITED
    assert g.check(2 * TS, 2 * TS, awaited_ns=2 * TS) is None
    assert g.check(3 * TS, 3 * TS, foreign=True) is Cause.FOREIGN
    assert g.reject(Cause.NOT_AWAITED) is Cause.NOT_AWAITED
    assert g.counts == {"foreign": 1, "out_of_range": 0, "duplicate": 0, "out_of_order": 0,
                        "stale": 0, "future": 0, "not_awaited": 2}
    assert g.summary() == "1 accepted; foreign 1, not_awaited 2"


def test_representable_is_the_int32_seconds_range():
    assert representable(0) and representable(MAX_STAMP_NS)
    assert not representable(-1) and not representable(MAX_STAMP_NS + 1)
    assert MAX_STAMP_NS // S == 2 ** 31 - 1


def test_clip_limits_log_lines():
    assert clip("short") == "short"
    long = "x" * 404_000
    out = clip(long)
    assert len(out) <= 1000 and out.endswith("more characters)") and "403" in out


def test_stamp_gaps_on_the_grid_count_missing_samples():
    g = StampGuard(S, grid_ns=TS)
    for k in (0, 1, 2, 5, 6, 10):
        assert g.check(k * TS) is None
    assert g.missing == 2 + 3
    g.check(10 * TS + 7)                  # off the grid: not judged
    assert g.missing == 5


def test_references_are_ordered_by_stamp_then_revision():
    g = StampGuard(S, max_ns=MAX_REVISION_KEY)
    assert g.check(revision_key(0, 1)) is None
    assert g.check(revision_key(0, 2)) is None
    assert g.check(revision_key(0, 2)) is Cause.DUPLICATE
    assert g.check(revision_key(0, 1)) is Cause.OUT_OF_ORDER
    assert g.check(revision_key(5 * S, 0)) is None          # a new stream, later start
    assert g.check(revision_key(MAX_STAMP_NS, 2 ** 32 - 1)) is None
    assert revision_key(1, 0) > revision_key(0, 2 ** 32 - 1)


def test_run_tokens_are_random_nonzero_and_not_seeded():
    import random

    random.seed(0)
    first = draw_token()
    random.seed(0)
    tokens = {first, draw_token(), *(draw_token() for _ in range(100))}
    assert len(tokens) == 102 and NO_TOKEN not in tokens
    assert all(0 < t < 2 ** 64 for t in tokens)


def test_a_paired_node_takes_only_its_token():
    p = Pairing(1234)
    # unpaired simulator: its own token and "no token"; another run's token is foreign
    assert not p.foreign(1234) and not p.foreign(NO_TOKEN) and p.foreign(99)
    p.pair(1234)
    assert not p.foreign(1234) and p.foreign(NO_TOKEN) and p.foreign(99)
    # unpaired controller: knows no token, takes any (third-party sources, bag replays)
    c = Pairing()
    assert not any(c.foreign(t) for t in (NO_TOKEN, 1, 2 ** 64 - 1))
    c.pair(77)
    assert c.foreign(NO_TOKEN) and c.foreign(78) and not c.foreign(77)
    c.pair(NO_TOKEN)                       # a simulator without tokens: only token-less ones
    assert not c.foreign(NO_TOKEN) and c.foreign(77)


def test_sequence_gaps_count_lost_samples_once():
    g = SequenceGaps()
    assert [g.observe(s) for s in (1, 2, 5, 6, 6, 3, 9)] == [0, 0, 2, 0, 0, 0, 2]
    assert g.missing == 4 and g.last == 9
    assert SequenceGaps().observe(0) == 0          # a sender without numbers
    first_lost = SequenceGaps()
    assert first_lost.observe(3) == 2              # numbering starts at 1 per token


def test_sender_gaps_follow_partner_and_foreign_senders_apart():
    g = SenderGaps(max_senders=2)
    assert g.observe(7, 1, True) == 0 and g.observe(7, 4, True) == 2     # the partner's
    assert g.observe(9, 3, False) == 2            # a foreign sender first seen at 3: 1, 2 lost
    assert g.observe(9, 5, False) == 1 and g.observe(8, 1, False) == 0
    assert (g.partner.missing, g.foreign_missing, g.foreign_numbered) == (2, 3, 6)
    g.observe(10, 2, False)                       # a third foreign sender: the oldest forgotten
    assert sorted(g.foreign) == [8, 10] and g.foreign_missing == 1
    assert g.observe(5, 0, False) == 0            # a sender without numbers loses nothing
