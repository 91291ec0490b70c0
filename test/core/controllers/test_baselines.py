"""The classical baselines (pid, lqr) fly the paper's trajectories in process with bounded
error, and the mpc plugin is the pipeline the scenario used to build (the same numbers)."""

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.controllers import make
from quad_mpc.controllers.lqr import HoverLqr
from quad_mpc.scenario import Scenario
from quad_sim.params import VehicleParams


def _with(name, controller, duration=None, **plant):
    m = Scenario.load(name).to_mapping()
    m["controller"] = {"preset": "fast", "name": controller}
    m["plant"].update(plant)
    if duration is not None:
        m["duration"] = duration
    return Scenario.from_mapping(m)


def _errors(run):
    ref = run.reference_positions()
    return np.linalg.norm(run.states[:, :3] - ref, axis=1)


@pytest.mark.parametrize("controller", ["pid", "lqr"])
@pytest.mark.parametrize("traj,limit", [("circle", 0.1), ("helix", 0.1),
                                        ("complex_helix", 0.1)])
def test_baseline_tracks_the_paper_trajectories(controller, traj, limit):
    run = closed_loop.run(_with(traj, controller, duration=20.0))
    assert not run.error
    err = _errors(run)
    assert err.max() < limit, err.max()
    assert not any(run.status.fallback)


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_baseline_settles_on_the_step_with_a_disturbance(controller):
    run = closed_loop.run(_with("step", controller, input_disturbances=[
        {"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}]))
    assert not run.error
    err = _errors(run)
    assert err[-1] < 0.05, err[-1]            # offset-free: integrators / d_hat
    assert err.max() < 6.2                      # the step itself is 6.16 m
    lower, upper = run.lower, run.upper
    assert (run.controls >= lower).all() and (run.controls <= upper).all()


def test_mpc_plugin_flies_the_numbers_of_the_pipeline():
    s = Scenario.load("circle").with_changes(duration=1.0)
    pipe = s.build_pipeline()
    plugin = s.build_controller()
    y = np.array([0.0, 1.0, -4.0, 0.0, 0.0, 0.0])
    ref = s.build_reference()
    for k in range(5):
        t = k * s.control_period
        np.testing.assert_array_equal(pipe.step(t, y, ref).result.u,
                                      plugin.update(t, y, ref).result.u)
        y = y + 0.001


def test_lqr_gain_stabilizes_the_hover_model():
    from quad_mpc.linearization import hover_model

    vehicle = VehicleParams()
    lqr = HoverLqr(vehicle, 0.02)
    model = hover_model(vehicle, 0.02)
    closed = model.Ad - model.Bd @ lqr.gain
    assert np.abs(np.linalg.eigvals(closed)).max() < 1.0


def test_pid_settings_change_the_flight():
    vehicle = VehicleParams()
    soft = make("pid", vehicle, 0.02, {"position_p": [0.5, 0.5, 0.5]})
    hard = make("pid", vehicle, 0.02)
    y = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    from quad_mpc.trajectories import make_trajectory

    ref = make_trajectory({"type": "setpoint", "position": [0.0, 0.0, 0.0]})
    assert abs(soft.update(0.0, y, ref).result.u[2]) < abs(hard.update(0.0, y, ref).result.u[2])
