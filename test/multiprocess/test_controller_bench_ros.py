"""controller-bench --ros: one small cell (pid on a short circle) flown through the four node
processes, on the test's own ROS domain, gives the same metrics as flown in process."""

from __future__ import annotations

import csv
import os

import pytest

from quad_mpc.tools.controller_bench.cli import main

pytestmark = pytest.mark.multiprocess

CELL = ["--controllers", "pid", "--trajectories", "circle", "--conditions", "wind",
        "--duration", "3.0", "--jobs", "0"]


def _row(out) -> dict[str, str]:
    (row,) = csv.DictReader((out / "controller_bench.csv").open())
    return row


def test_ros_cell_equals_in_process(tmp_path):
    assert main([*CELL, "--out", str(tmp_path / "local")]) == 0
    domain = os.environ["ROS_DOMAIN_ID"]
    assert main([*CELL, "--ros", "--domain-base", domain, "--out", str(tmp_path / "ros")]) == 0
    local, ros = _row(tmp_path / "local"), _row(tmp_path / "ros")
    assert ros["error"] == "" and ros["verdict"] == local["verdict"]
    assert (tmp_path / "ros" / "bags" / "pid-circle-wind").is_dir()
    for key in ("nrmse_pct", "rmse_m", "max_error_m"):
        assert float(ros[key]) == pytest.approx(float(local[key]), abs=1e-9), key
