"""StartWait: what a node waiting to start misses, said while it waits, and its timeout."""

from __future__ import annotations

import doctest

import pytest

import quad_mpc.startwait
from quad_mpc.startwait import GraphCounts, StartConditions, StartWait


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


def test_the_delay_counts_from_when_the_conditions_last_came():
    wait = StartWait(delay=1.0)
    assert not wait.held(True, 0.0) and not wait.held(True, 0.9)
    assert not wait.held(False, 1.0)          # a break restarts the delay
    assert not wait.held(True, 1.5) and wait.held(True, 2.5)
    assert StartWait().held(True, 0.0) and not StartWait().held(False, 0.0)
    with pytest.raises(ValueError, match="delay"):
        StartWait(delay=-1.0)


def _conditions(lockstep=True):
    return StartConditions(lockstep=lockstep, min_state_readers=1, min_measurement_readers=2,
                           state_topic="/quad/state", measurement_topic="/quad/measurement",
                           control_topic="quad/control")


def test_realtime_needs_only_the_state_readers():
    assert _conditions(False).missing(GraphCounts(1)) == []
    assert _conditions(False).missing(GraphCounts(0)) == [
        "1 subscriber(s) of /quad/state (min_state_subscribers; have 0: is the recorder "
        "running?)"]


def test_lockstep_names_every_missing_condition_in_order():
    c = _conditions()
    assert c.missing(GraphCounts(0)) == [
        "1 subscriber(s) of /quad/state (min_state_subscribers; have 0: is the recorder "
        "running?)",
        "a controller's confirmation of the configuration (mpc_node holding a reference)",
        "2 subscriber(s) of /quad/measurement (min_measurement_subscribers; have 0)",
        "a publisher of quad/control",
        "2 subscriber(s) of quad/control (have 0)"]
    confirmed = GraphCounts(1, 2, 1, 2, confirmed=True)
    assert c.missing(confirmed, "/quad/mpc_node") == [
        "the subscription of /quad/mpc_node to the measurement"]
    ready = GraphCounts(1, 2, 1, 2, confirmed=True, controller_subscribed=True)
    assert c.missing(ready, "/quad/mpc_node") == []
    assert c.missing(GraphCounts(1, 2, 1, 1, True, True)) == [
        "2 subscriber(s) of quad/control (have 1)"]
