"""Time integrity and floods, CI-sized (campaign 6 of bench/faults; full counts:
``bench/reliability.py --full --only stamps``)."""

from __future__ import annotations

import pytest

from bench.faults.common import CI
from bench.faults.stamps import flood_campaign, injection_campaign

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


def test_a_flood_is_answered_or_counted_lost():
    fig = flood_campaign(CI["flood"])
    print({k: v for k, v in fig.items() if k != "log_tail"})
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    assert fig["accounted"] == fig["sent"], fig
    assert fig["lost (MpcStatus)"] == 0 or fig["lost logged"], fig["log_tail"]
