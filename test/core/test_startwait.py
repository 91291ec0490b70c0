"""StartWait: what a node waiting to start misses, said while it waits, and its timeout."""

from __future__ import annotations

import doctest

import pytest

import quad_mpc.startwait
from quad_mpc.startwait import StartWait


def test_the_examples_run():
    assert doctest.testmod(quad_mpc.startwait).failed == 0


def test_nothing_is_said_when_the_conditions_come_in_time():
    wait = StartWait(timeout=3.0, report_period=1.0)
    assert wait.update(["a controller"], 0.0) == (None, False)
    assert wait.update(["a controller"], 0.5) == (None, False)
    assert wait.update([], 0.9) == (None, False)


def test_missing_conditions_are_named_once_per_period_then_it_gives_up():
    wait = StartWait(timeout=10.0, report_period=2.0)
    said = [wait.update(["1 subscriber(s) of /quad/state"], t * 0.5) for t in range(21)]
    messages = [m for m, _ in said if m]
    assert len(messages) == 5 and all("/quad/state" in m for m in messages)
    assert [out for _, out in said].index(True) == 20
    assert "gave up after 10.0 s" in said[-1][0]


def test_without_a_timeout_it_waits_forever_and_keeps_saying_so():
    wait = StartWait(timeout=0.0, report_period=5.0)
    assert not any(wait.update(["x"], float(t))[1] for t in range(0, 10_000, 5))
    assert wait.update(["x"], 10_005.0)[0].startswith("waiting 10005.0 s")


@pytest.mark.parametrize("timeout, period", [(-1.0, 5.0), (1.0, 0.0)])
def test_wrong_settings_are_refused(timeout, period):
    with pytest.raises(ValueError, match="must be"):
        StartWait(timeout, period)
