"""The README's "Running things by hand" block, extracted from README.md and run as written
(bootstrap skipped: the environment is built; replay and reproduce left out: they are tested
on their own). The circle is flown, analyze exits 0, and the bag's RMSE equals the in-process
run of the same scenario, which reproduce's ROS runs equal (test_reproduce)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import compute, evaluate
from quad_mpc.scenario import Scenario

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]


def by_hand_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Running things by hand", 1)[1]
    return re.search(r"```bash\n(.*?)```", section, re.S).group(1)


def test_readme_by_hand_block_flies_the_circle(tmp_path):
    lines = []
    for line in by_hand_block().replace("\\\n", " ").splitlines():
        cmd = line.split("  #")[0].strip()
        if not cmd or cmd.startswith(("scripts/bootstrap.sh", "replay ", "reproduce ")):
            continue
        if cmd == "source env.sh":
            cmd = f"source {ROOT}/env.sh && cd {tmp_path} && ln -s {ROOT}/config config"
        lines.append(cmd)
    script = "set -e\n" + "\n".join(lines) + "\n"
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (script, out.stdout[-3000:], out.stderr[-3000:])
    assert "Traceback" not in out.stderr
    bag = tmp_path / "bags" / "my_run"
    assert (bag / "figures").is_dir()
    duration = float(re.search(r"duration:=([0-9.]+)", script).group(1))
    scenario = Scenario.load("circle").with_changes(duration=duration)
    ros = compute(bag).to_json()["tracking"]
    local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
    for ax in "xyz":
        assert abs(ros[ax]["rmse"] - local[ax]["rmse"]) <= 1e-9, (ax, ros[ax], local[ax])
    assert ros["xyz"]["rmse"] < 0.5        # the circle was flown, not a hover
