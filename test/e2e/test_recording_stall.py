"""Recording integrity with a stalled recorder (issue 8): a fast lockstep run whose recorder is
frozen for a moment (SIGSTOP ... SIGCONT: what a disk stall, swapping or a CPU-starved
process look like to DDS).

The paper's 4 Hz configuration runs at ~20x real time in lockstep: sim_node then publishes
/quad/state at over 2,000 messages/s, in bursts of 25 per control step (and /clock and
/quad/odom once per control step here: launch's mirror_period is the control period when it
is 0.1 s or more). Messages a frozen reader misses must come back through the reliable
protocol once it runs again, and they do only if the writer still holds them: qos.DATA's depth
is that repair window. With the 200 it had, a CPU-starved recorder lost up to 1,502 of 6,301
states of a run.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from quad_mpc.ros import launch
from quad_mpc.bag import BagReader
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

pytestmark = pytest.mark.e2e

#: Topic -> its grid: the output grid, or the control grid (launch's mirror_period = Ts here).
GRID_TOPICS = {"/quad/state": "output", "/clock": "control", "/quad/odom": "control"}
FREEZE = 0.5        # wall seconds the recorder is stopped (~1,000 grid messages per topic)


def _stamp_ns(topic: str, msg) -> int:
    t = msg.clock if topic == "/clock" else msg.header.stamp
    return t.sec * 1_000_000_000 + t.nanosec


def _pid_of(executable: str, marker: str) -> int | None:
    """The process running ``executable`` with ``marker`` in its command line."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if executable in cmd and marker in cmd:
            return int(entry.name)
    return None


def _freeze_recorder_once(logs: Path, report: dict) -> None:
    """Wait for the run to start, then stop the recorder for FREEZE s."""
    deadline = time.monotonic() + 60.0
    sim_log = logs / "sim_node.log"
    while time.monotonic() < deadline:
        if sim_log.exists() and "starting the run" in sim_log.read_text():
            break
        time.sleep(0.01)
    time.sleep(0.5)
    pid = _pid_of("recorder_node", str(logs))
    if pid is None:
        return
    os.kill(pid, signal.SIGSTOP)
    time.sleep(FREEZE)
    os.kill(pid, signal.SIGCONT)
    report["frozen"] = True


def test_no_message_lost_when_the_recorder_stalls(tmp_path):
    # One period of the paper's circle (63 s simulated, ~3 s of wall time in lockstep).
    scenario = reproduce._variant(Scenario.load("circle"), "circle_paper_stall", "paper", 0.0)
    bag_dir = tmp_path / "bag"
    report: dict = {}
    freezer = threading.Thread(target=_freeze_recorder_once,
                               args=(tmp_path / "bag_logs", report), daemon=True)
    freezer.start()
    run = launch.run_ros(scenario, bag_dir, timeout=300)
    freezer.join(5.0)
    assert report.get("frozen"), "the recorder was not frozen during the run"
    assert run.ok, run.exit_codes
    reader = BagReader(run.bag_dir)
    assert not reader.truncated and not reader.warnings, reader.warnings
    for topic, grid in GRID_TOPICS.items():
        period = scenario.output_dt if grid == "output" else scenario.control_period
        step_ns = round(period * 1e9)
        n_grid = scenario.n_steps * round(scenario.control_period / period) + 1
        stamps = sorted(_stamp_ns(topic, m.decoded) for m in reader.messages(topics=[topic]))
        missing = sorted({k * step_ns for k in range(n_grid)} - set(stamps))
        assert stamps == [k * step_ns for k in range(n_grid)], (
            f"{topic}: {len(missing)} of {n_grid} grid messages missing (t = "
            f"{[t * 1e-9 for t in missing[:5]]} ... {[t * 1e-9 for t in missing[-5:]]} s, "
            f"grid end {(n_grid - 1) * step_ns * 1e-9} s), {len(stamps)} recorded")
    assert reader.counts["/quad/measurement"] == scenario.n_steps
    # Every measurement answered once, plus the controller's final safe command.
    assert reader.counts["/quad/control"] == scenario.n_steps + 1
    log = (run.logs / "recorder_node.log").read_text()
    assert "missing" not in log and "may have overflowed" not in log, log
