"""End to end: the LTV MPC and the NMPC (with their EKF) through the four node processes in
lockstep give the in-process run's numbers bit for bit, on a short cell of the envelope grid."""

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import extract
from quad_mpc.tools.reproduce.envelope import Cell, cell_scenario

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("model,duration", [("ltv", 3.0), ("nmpc", 1.5)])
def test_ros_run_is_bit_identical_to_in_process(fly, model, duration):
    # 2 rad/s, mismatched plant: the controller works along a tilted plan (40 deg) and the
    # disturbance estimate moves, so every part of the step matters; 150 / 75 steps (the NMPC
    # takes 30-60 ms a step).
    scenario = cell_scenario(Cell(model, 2.0, "mismatched")).with_changes(duration=duration)
    assert scenario.mpc_config().model == model and scenario.mpc_config().solver == "daqp"
    flight = fly(scenario, timeout=240)
    assert not flight.error and flight.exit_codes, flight.error
    bag = extract(flight.bag)
    local = closed_loop.run(scenario)
    assert bag.states.shape == local.states.shape and bag.controls.shape == local.controls.shape
    assert np.array_equal(bag.t_ns, local.t_ns)
    assert np.array_equal(bag.controls, local.controls)
    assert np.array_equal(bag.states, local.states)
    # Not a pair of equal failures: the vehicle follows the circle after the start.
    ref = scenario.build_trajectory().sample_many(local.t)
    err = np.linalg.norm(local.states[:, :2] - ref.position[:, :2], axis=1)
    assert err[-1] < 0.5 and not np.sum(local.status.fallback)
