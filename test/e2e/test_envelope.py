"""End to end: the LTV MPC (and its EKF) through the four node processes in lockstep gives the
in-process run's numbers bit for bit, on a short cell of the envelope grid."""

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import extract
from quad_mpc.ros import launch
from quad_mpc.tools.reproduce.envelope import Cell, cell_scenario

pytestmark = pytest.mark.e2e


def test_ltv_ros_run_is_bit_identical_to_in_process(tmp_path):
    # 2 rad/s, mismatched plant: the LTV re-linearizes along a tilted plan (40 deg) and the
    # disturbance estimate moves, so every part of the step matters; 3 s = 150 steps.
    scenario = cell_scenario(Cell("ltv", 2.0, "mismatched")).with_changes(duration=3.0)
    assert scenario.mpc_config().model == "ltv" and scenario.mpc_config().solver == "daqp"
    ros = launch.run_ros(scenario, tmp_path / "bag", timeout=240)
    assert ros.ok, ros.exit_codes
    bag = extract(ros.bag_dir)
    local = closed_loop.run(scenario)
    assert bag.states.shape == local.states.shape and bag.controls.shape == local.controls.shape
    assert np.array_equal(bag.t_ns, local.t_ns)
    assert np.array_equal(bag.controls, local.controls)
    assert np.array_equal(bag.states, local.states)
    # Not a pair of equal failures: the vehicle follows the circle after the start.
    ref = scenario.build_trajectory().sample_many(local.t)
    err = np.linalg.norm(local.states[:, :2] - ref.position[:, :2], axis=1)
    assert err[-1] < 0.3 and not np.sum(local.status.fallback)
