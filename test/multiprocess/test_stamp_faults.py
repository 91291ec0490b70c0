"""Time integrity and floods, CI-sized (campaign 6 of bench/faults; full counts:
``bench/reliability.py --full --only stamps``)."""

from __future__ import annotations

import pytest

from bench.faults.common import CI
from bench.faults.stamps import (control_flood_campaign, flood_campaign, injection_campaign,
                                 measurement_flood_campaign, reference_flood_campaign)

pytestmark = pytest.mark.multiprocess


def test_wrong_stamps_reach_neither_estimator_nor_plant():
    fig = injection_campaign(CI["stamps"])
    print({k: v for k, v in fig.items() if k != "log_tail"})
    assert fig["tracebacks"] == 0 and fig["sim exit codes"] == (0, 0), fig["log_tail"]
    assert fig["mpc exit codes"] == (0, 0), fig["log_tail"]
    assert fig["injected"] >= CI["stamps"]
    assert fig["reached the estimator"] == 0 and fig["reached the plant"] == 0, fig
    assert fig["reference revisions accepted beyond the clean run"] == 0, fig
    assert fig["states bit-identical"], fig
    # the injections the nodes took are counted; the last bursts may still be queued when a
    # node stops (the sim ends its run, the controller is stopped) and a latched reference
    # flood overwrites itself, hence no equality
    sent = fig["sent"]
    assert 0 < fig["mpc rejections counted"] <= sent["measurements"] + sent["references"], fig
    assert 0 < sum(fig["sim rejections"].values()) <= sent["controls"], fig
    # the pairing: every run its own token; foreign senders and the replayed earlier run
    # (stamps the rules alone would accept) were rejected as such by both nodes
    assert len(set(fig["tokens (earlier, clean, dirty)"])) == 3, fig
    assert fig["kinds"]["foreign"] > 0 and fig["kinds"]["replayed earlier run"] > 0, fig
    assert fig["sim rejections"].get("foreign", 0) > 0, fig
    assert fig["mpc measurement rejections"].get("foreign", 0) > 0, fig
    assert fig["mpc status"]["rejected_foreign"] > 0, fig
    assert fig["controller's controls lost (sequence gaps)"] == (0, 0), fig


def test_a_flood_is_answered_or_counted_lost():
    fig = flood_campaign(CI["flood"])
    print({k: v for k, v in fig.items() if k != "log_tail"})
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    assert fig["accounted"] == fig["sent"], fig
    assert fig["lost (MpcStatus)"] == 0 or fig["lost logged"], fig["log_tail"]


def test_a_control_flood_is_counted_and_does_not_stall_the_run():
    """5,000 controls of a foreign controller at once into a lockstep run: every one rejected
    or reported lost, none applied, the run unharmed (the keep-all control queue)."""
    fig = control_flood_campaign(CI["flood"])
    print(fig)
    assert fig["flood during the run"], fig
    assert fig["sim exit codes"] == (0, 0), fig
    # every control up to the flooder's last that arrived is rejected or counted lost; on a
    # loaded machine the run can end before the flood's last ones arrive
    assert 0 < fig["numbered up to the last arrival"] <= fig["sent"], fig
    assert fig["not accounted"] == 0, fig
    assert fig["reached the plant"] == 0 and fig["states bit-identical"], fig
    assert fig["controller's controls lost (sequence gaps)"] == 0, fig


def test_a_foreign_measurement_flood_is_counted_and_does_not_stall_the_run():
    """5,000 numbered measurements of a foreign sensor at once into a lockstep run: every one
    rejected as foreign or counted lost from its sequence gaps, none estimated, and the run
    unharmed: a measurement of the simulator's that the flood pushed out of mpc_node's queue
    is sent again after ``resend_period`` (it was a lockstep stall before).

    The precondition is established, not hoped for: the flood starts once the run is seen
    running, and counts only once mpc_node's status accounts for all of it, or the run has gone
    on 1 s (``AFTER_FLOOD`` instants) after it, while the simulator still runs; a run that
    ended first is flown again, longer (``durations``). The final status must account for
    all of it either way."""
    fig = measurement_flood_campaign(CI["flood"])
    print(fig)
    assert fig["flood during the run"], fig
    assert fig["mpc rejected foreign (last MpcStatus)"] + fig["mpc messages lost"] >= fig["sent"]
    assert fig["sim exit codes"] == (0, 0) and fig["mpc alive"], fig
    assert fig["reached the estimator"] == 0 and fig["states bit-identical"], fig
    assert 0 < fig["numbered up to the last arrival"] <= fig["sent"], fig
    assert fig["not accounted"] == 0, fig
    assert fig["mpc rejected foreign"] > 0, fig


def test_a_reference_flood_is_taken_or_counted_lost():
    """5,000 revisions of one reference at once: the latched depth-1 queue keeps the newest;
    each revision is taken or counted lost, the last one is in use, the node still answers."""
    fig = reference_flood_campaign(CI["flood"])
    print({k: v for k, v in fig.items() if k != "log_tail"})
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    assert fig["last revision taken"], fig["log_tail"]
    assert fig["accounted"] == fig["sent"] and fig["taken"] >= 1, fig
