"""campaign --ros: one short run through the four node processes (lockstep) on a local Dask
worker, in the ROS domain the campaign chose for that worker, equals the in-process run."""

from __future__ import annotations

import json
import os

import pytest
import yaml

from quad_mpc.tools.campaign import main
from quad_mpc.tools.campaign.execute import execute_one
from quad_mpc.tools.campaign.sample import expand
from quad_mpc.tools.campaign.spec import load_campaign

pytestmark = pytest.mark.multiprocess


def test_ros_case_runs_in_its_worker_domain(tmp_path):
    path = tmp_path / "ros.yaml"
    path.write_text(yaml.safe_dump({
        "name": "ros_small", "base": "step", "samples": 1, "seed": 1,
        "overrides": {"duration": 1.0, "controller.preset": "fast"},
        "random": {"plant.mismatch.mass": {"uniform": [0.9, 1.1]}}}))
    base = (int(os.environ["ROS_DOMAIN_ID"]) + 1) % 100   # not the session's own domain
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--ros", "--jobs", "1",
                 "--domain-base", str(base)]) == 0
    (run,) = expand(*load_campaign(path), ros=True)
    result = json.loads((out / "cache" / f"{run.key}.json").read_text())
    assert result["error"] == "", result
    assert result["ros_domain_id"] == base        # worker 0 of the local cluster
    assert (out / "bags" / run.mapping["name"]).is_dir()
    local = execute_one(run.mapping)
    for ax in "xyz":
        assert result[f"rmse_{ax}"] == pytest.approx(local[f"rmse_{ax}"], abs=1e-12)
