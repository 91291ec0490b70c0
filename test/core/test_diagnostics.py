"""quad_mpc.diagnostics: the diagnostic_updater conventions (names, levels, merged summaries,
key-values) and the per-period helpers, without ROS."""

from __future__ import annotations

import math

import pytest

from quad_mpc import diagnostics as dg


def test_statuses_are_named_node_colon_task_in_registration_order():
    up = dg.Updater("sim_node", hardware_id="uav2")
    up.add("simulation", lambda s: s.summary(dg.OK, "running"))
    up.add("qos", lambda s: None)
    out = up.update()
    assert [(s.name, s.level, s.message, s.hardware_id) for s in out] == [
        ("sim_node: simulation", dg.OK, "running", "uav2"),
        ("sim_node: qos", dg.OK, "OK", "uav2")]   # no message set: the level's name
    assert up.tasks == ("simulation", "qos")


def test_a_task_is_registered_once():
    up = dg.Updater("n")
    up.add("a", lambda s: None)
    with pytest.raises(ValueError, match="registered twice"):
        up.add("a", lambda s: None)
    with pytest.raises(ValueError, match="empty"):
        up.add("", lambda s: None)


def test_a_failing_task_is_an_error_and_the_others_still_report():
    up = dg.Updater("n")
    up.add("broken", lambda s: 1 / 0)
    up.add("fine", lambda s: s.summary(dg.OK, "fine"))
    broken, fine = up.update()
    assert broken.level == dg.ERROR and "ZeroDivisionError" in broken.message
    assert (fine.level, fine.message) == (dg.OK, "fine")


def test_merge_keeps_the_worst_level_and_joins_its_messages():
    s = dg.TaskStatus()
    s.merge(dg.WARN, "a")
    s.merge(dg.OK, "ignored")
    s.merge(dg.WARN, "b")
    assert (s.level, s.message) == (dg.WARN, "a; b")
    s.merge(dg.ERROR, "c")
    assert (s.level, s.message) == (dg.ERROR, "c")


@pytest.mark.parametrize("value,level", [(0.5, dg.OK), (1.5, dg.WARN), (2.5, dg.ERROR)])
def test_check_against_limits(value, level):
    s = dg.TaskStatus()
    s.check("solve time [s]", value, warn=1.0, error=2.0)
    assert s.level == level
    assert s.values == [("solve time [s]", dg.text(value))]
    assert (level == dg.OK) == (s.message == "")


def test_values_are_text():
    assert dg.text(0.1234567) == "0.123457" and dg.text(True) == "true"
    assert dg.text(math.inf) == "inf" and dg.text(3) == "3"


def test_increase_and_window_cover_each_period_once():
    inc = dg.Increase()
    assert [inc(t, "a") for t in (0, 2, 2, 5)] == [0, 2, 0, 3]
    assert inc(1, "b") == 1          # per key
    w = dg.Window()
    for v in (0.1, 0.3, 0.2):
        w.add(v)
    n, mean, peak = w.take()
    assert n == 3 and mean == pytest.approx(0.2) and peak == 0.3
    assert w.take()[0] == 0


def test_the_module_examples_run():
    import doctest

    assert doctest.testmod(dg).failed == 0
