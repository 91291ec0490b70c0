"""Fault-injection campaigns, CI-sized: the contract each campaign must meet.

The campaigns themselves live in ``bench/faults`` (one module each, described there);
``bench/reliability.py --full`` runs their full counts.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from bench.faults.common import CI, REPO, SAMPLE_BAG
from quad_mpc.testing.faults import TS
from bench.faults.corrupt import corrupt_bag_campaign, run_analyze
from bench.faults.dropouts import dropout_campaign
from bench.faults.interrupt import (early_interrupt_campaign, interrupt_campaign,
                                    replay_interrupt_campaign)
from bench.faults.malformed import MEASUREMENT_FAULTS, REFERENCE_FAULTS, malformed_campaign
from bench.faults.recording import recording_campaign
from bench.faults.sigint import sigint_campaign
from quad_mpc.ros.process import executable

pytestmark = pytest.mark.multiprocess

def check_malformed(fig: dict) -> None:
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    assert fig["unanswered"] == 0
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0, fig
    assert fig["wrong mode"] == 0, fig
    assert fig["uncounted rejections"] == 0
    assert fig["rejected_total"] == fig["expected_rejections"] == (
        fig["bad measurements"] + fig["bad references"]), fig


def test_malformed_messages_to_a_running_mpc_node():
    fig = malformed_campaign(CI["malformed"])
    print({k: v for k, v in fig.items() if k not in ("log_tail", "kinds")})
    check_malformed(fig)
    assert set(MEASUREMENT_FAULTS) <= set(fig["kinds"]) or CI["malformed"] < 30
    assert set(REFERENCE_FAULTS) <= set(fig["kinds"]) or CI["malformed"] < 30


def check_dropouts(fig: dict, state_timeout: float = 0.2) -> None:
    """The guarantees that hold at any load (bench/faults/dropouts.py): each loss detected,
    never early, every command after the timeout the safe one, at most ``state_timeout / Ts
    + 2`` control ticks on the last measurement before it is stale, and a stale reference
    stays stale. The wall-clock latencies are figures (bench/reliability.py prints them, with
    docs/reliability.md's spec state_timeout + Ts): a starved process delays them unboundedly."""
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    n = fig["state cycles"]
    assert fig["state detected"] == fig["state resumed"] == n, fig
    assert fig["reference detected"] == fig["reference resumed"] == fig["reference cycles"]
    assert fig["state early"] == 0 and fig["reference early"] == 0, fig
    assert fig["wrong command or mode"] == 0, fig
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0, fig
    ticks = fig["normal ticks on the last measurement"]
    assert len(ticks) == n and max(ticks) <= round(state_timeout / TS) + 2, ticks
    assert fig["normal after stale reference"] == 0, fig


def test_measurement_and_reference_dropouts_in_realtime_mode():
    fig = dropout_campaign(CI["dropouts"])
    print({k: (np.round(v, 4).tolist() if isinstance(v, list) else v)
           for k, v in fig.items() if k != "log_tail"})
    check_dropouts(fig)


#: What the kill test allows a SIGKILL to lose, and the topics' tails to differ by [s, wall]:
#: the documented 0.25 s (flush_period 0.1 s; bench/reliability.py --only kills measures it
#: beside 2 CPU hogs) with a margin for a test machine under `make test` or
#: scripts/test-under-load.sh, whose recorder may get a tenth of a core for a while.
KILL_LOSS_LIMIT = 1.0
#: Kills come this long into the run [s]: later than the limit, so that a recorder that
#: writes nothing after its first chunk loses more than KILL_LOSS_LIMIT and fails the check
#: (test_a_recorder_that_never_flushes_fails_the_kill_check).
KILL_WINDOW = (1.5, 3.0)


def test_recording_survives_clean_stops_and_a_killed_recorder():
    """A killed recorder's bag holds what it received up to shortly before the kill (within
    KILL_LOSS_LIMIT; the 0.25 s figure under CPU load is bench/reliability.py's) and,
    reindexed, is read by rosbags and python mcap's indexed reader."""
    fig = recording_campaign(CI["clean_stops"], CI["kills"], loss_limit=KILL_LOSS_LIMIT,
                             kill_window=KILL_WINDOW)
    print({k: v for k, v in fig.items() if k != "problems"})
    assert fig["problems"] == [], json.dumps(fig["problems"], indent=1)[-6000:]
    assert fig["clean ok"] == CI["clean_stops"] and fig["kill ok"] == CI["kills"]
    assert fig["recovered"] == fig["readable elsewhere"] == CI["kills"]


def test_a_recorder_that_never_flushes_fails_the_kill_check():
    """The check above can fail: a recorder that writes only its first chunk (an hour's
    flush_period, 1 GB chunks) loses everything of the run to the kill."""
    fig = recording_campaign(0, 1, loss_limit=KILL_LOSS_LIMIT, kill_window=KILL_WINDOW,
                             recorder_params={"flush_period": 3600.0,
                                              "chunk_size": 1 << 30})
    problems = [p for run in fig["problems"] for p in run["problems"]]
    assert fig["kill ok"] == 0 and any(p.startswith("lost ") for p in problems), problems


def test_ctrl_c_and_sigterm_to_reproduce_leave_nothing_behind():
    """Signalled at random moments (starting, flying, analysing, reporting): no child left,
    every bag closed, exit 130 / 143. The children get 4.5 s before SIGKILL, so they are gone
    within 5 s at any load (bench/reliability.py prints the distribution); reproduce itself
    then writes its report, which a loaded machine makes slow (not bounded here)."""
    fig = interrupt_campaign(CI["interrupts"])
    print({k: v for k, v in fig.items() if k != "problems"})
    assert fig["problems"] == [], json.dumps(fig["problems"], indent=1)[-6000:]
    assert fig["orphans"] == fig["unclosed bags"] == fig["bad exit"] == fig["hung"] == 0


def test_ctrl_c_and_sigterm_to_replay_stop_its_controller_and_leave_nothing_behind():
    """replay --regression runs a fresh mpc_node: signalled while it starts, connects or
    answers, replay stops it (within 5 s at any load: 3 s of grace, then SIGKILL), leaves no
    process and exits 130 (SIGINT) / 143 (SIGTERM)."""
    fig = replay_interrupt_campaign(CI["replay_interrupts"], SAMPLE_BAG)
    print({k: v for k, v in fig.items() if k != "problems"})
    assert fig["problems"] == [], json.dumps(fig["problems"], indent=1)[-6000:]
    assert fig["signalled"] == CI["replay_interrupts"], fig
    assert fig["orphans"] == fig["bad exit"] == fig["over 5 s"] == fig["hung"] == 0


def test_ctrl_c_and_sigterm_in_the_first_moments_of_reproduce_and_replay():
    """Signalled while the console-script wrapper and the application still import (0-0.4 s
    after the wrapper's first line): exit 130 / 143, never Python's KeyboardInterrupt traceback
    or death by the signal (both before the handlers moved to the wrapper's first line)."""
    fig = early_interrupt_campaign(CI["early_interrupts"])
    print({k: (np.round(v, 3).tolist() if isinstance(v, list) else v)
           for k, v in fig.items() if k != "problems"})
    assert fig["problems"] == [], json.dumps(fig["problems"], indent=1)[-6000:]
    assert fig["signalled"] + fig["finished first"] == fig["attempts"] == 2 * CI[
        "early_interrupts"], fig
    assert fig["orphans"] == fig["bad exit"] == fig["tracebacks"] == fig["hung"] == 0


def test_sigint_stops_a_busy_mpc_node():
    """OSQP installs its own SIGINT handler while it solves ("Solver interrupted" on stdout):
    a SIGINT landing in a solve never reaches the node's handler, which keeps running (the
    recording campaign saw mpc_node ignore 8 of 120 SIGINTs until SIGKILLed 10 s later)."""
    fig = sigint_campaign(CI["sigint"])
    print({k: v for k, v in fig.items()})
    assert fig["ignored"] == 0 and fig["bad exit"] == 0, fig
    assert fig["clean"] == fig["attempts"] == fig["safe_stop seen"], fig
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0


def test_corrupted_copies_of_the_sample_bag_through_the_analyze_cli():
    assert run_analyze(SAMPLE_BAG, 60.0)["code"] == 0     # the intact bag is analysed
    # a hang is minutes; under the load of a busy CI machine one analyze took over 10 s
    fig = corrupt_bag_campaign(CI["corrupt_bags"], cap=60.0)
    print({k: v for k, v in fig.items() if k != "failures"})
    assert fig["failures"] == [], json.dumps(fig["failures"], indent=1)[-6000:]
    assert fig["exit 0 (partial, warning)"] > 0 and fig["exit 2 (clean error)"] > 0


@pytest.mark.parametrize("command", [["analyze", "--json"], ["bag", "info"]])
def test_bag_clis_into_a_closed_pipe_print_no_traceback(command):
    """`analyze BAG | head` and `python -m quad_mpc.bag info BAG | head`: the reader closes the
    pipe early; the tool must end without a traceback (analyze: exit 1, no message)."""
    if command[0] == "analyze":
        argv = [executable("analyze"), str(SAMPLE_BAG), *command[1:]]
    else:
        argv = [sys.executable, "-m", "quad_mpc.bag", command[1], str(SAMPLE_BAG)]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    p.stdout.close()               # like `| head` having exited before the tool writes
    err = p.stderr.read().decode()
    p.wait(60)
    assert "Traceback" not in err, err
    assert p.returncode in (0, 1), (p.returncode, err)
