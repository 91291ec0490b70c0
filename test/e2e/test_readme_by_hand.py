"""The README's "Running by hand" block, run as written (the one-time bootstrap left out: the
environment is built): the circle is flown, analyze and replay exit 0, and the bag's RMSE
equals the in-process run of the same scenario, which reproduce's ROS runs equal
(test_reproduce). Run again and interrupted with Ctrl-C, it leaves no process behind; with an
existing output directory the recorder refuses it and sim_node gives up loudly."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from doc_blocks import doc_block, runnable
from quad_mpc import closed_loop
from quad_mpc.analysis import compute, evaluate
from quad_mpc.scenario import Scenario

pytestmark = pytest.mark.e2e


def _session_processes(sid: int) -> list[str]:
    """Command lines of the live processes of session ``sid`` (the block's shell and nodes)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                found.append((stat.parent / "cmdline").read_bytes().replace(b"\0", b" ")
                             .decode(errors="replace"))
        except (OSError, IndexError, ValueError):
            continue
    return found


def _nodes_only(script: str) -> str:
    """The block up to the end of its subshell (the nodes), without analyze and replay."""
    return script.split("\n)\n", 1)[0] + "\n)\n"


def test_readme_by_hand_block_flies_the_circle(tmp_path):
    script = "set -e\n" + runnable(doc_block("by-hand"), tmp_path)
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (script, out.stdout[-3000:], out.stderr[-3000:])
    assert "Traceback" not in out.stderr
    (bag,) = (tmp_path / "bags").glob("by_hand_*")
    assert (bag / "figures").is_dir()
    duration = float(re.search(r"duration:=([0-9.]+)", script).group(1))
    scenario = Scenario.load("circle").with_changes(duration=duration)
    ros = compute(bag).to_json()["tracking"]
    local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
    for ax in "xyz":
        assert abs(ros[ax]["rmse"] - local[ax]["rmse"]) <= 1e-9, (ax, ros[ax], local[ax])
    assert ros["xyz"]["rmse"] < 0.5        # the circle was flown, not a hover

    # Again, as a user repeats it, and interrupted with Ctrl-C (the terminal signals the
    # foreground group: the subshell and every node it started) once the run flies.
    time.sleep(1.1)                         # the output directory is named by the second
    proc = subprocess.Popen(["bash", "-c", _nodes_only(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list((tmp_path / "bags").glob("by_hand_*/*.mcap"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read()
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)
    log = proc.communicate(timeout=60)[0]
    time.sleep(0.5)
    assert _session_processes(proc.pid) == [], log
    assert "Traceback" not in log, log


def test_a_rerun_into_an_existing_directory_fails_loudly(tmp_path):
    script = runnable(doc_block("by-hand"), tmp_path)
    script = _nodes_only(script).replace("start_timeout:=30.0", "start_timeout:=5.0")
    script = re.sub(r"^RUN=.*$", "RUN=bags/taken", script, flags=re.M)
    (tmp_path / "bags" / "taken").mkdir(parents=True)
    (tmp_path / "bags" / "taken" / "old.mcap").write_bytes(b"an earlier run")
    started = time.monotonic()
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=120,
                         start_new_session=True)
    assert out.returncode == 2, (out.stdout[-2000:], out.stderr[-2000:])
    assert time.monotonic() - started < 60
    assert "missing: 1 subscriber(s) of /quad/state" in out.stderr, out.stderr[-2000:]
    assert "gave up after" in out.stderr and "Traceback" not in out.stderr
