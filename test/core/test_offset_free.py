"""The default estimators are offset-free under a side force and the paper's input bias.

The ``"input_lateral"`` disturbance model (the default of every preset but ``paper``): the
input bias of the paper plus a world-horizontal acceleration, the one steady disturbance an
input offset cannot stand for. Flown in process with :func:`quad_mpc.closed_loop.run`.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_mpc import closed_loop
from quad_mpc.heading import HeadingFrame
from quad_mpc.linearization import disturbance_matrices, disturbance_size, hover_model
from quad_mpc.mpc.symbolic import split_disturbance
from quad_mpc.scenario import Scenario
from quad_sim.params import VehicleParams

SIDE_FORCE = {"kind": "constant_force", "force": [0.0, 0.3, 0.0]}      # 0.47 m/s^2
BIAS = {"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]}


def hold(preset: str, estimator: dict, mpc: dict | None = None, duration: float = 16.0,
         mismatch: dict | None = None) -> np.ndarray:
    """Position error (3,) at the end of holding (1, 2, -4) under the side force and bias."""
    target = [1.0, 2.0, -4.0]
    scenario = Scenario.from_mapping({
        "name": "offset_free", "duration": duration,
        "controller": {"preset": preset, "mpc": mpc or {}, "estimator": estimator},
        "plant": {"initial_state": target + [0.0] * 9, "external": [SIDE_FORCE],
                  "input_disturbances": [BIAS], "mismatch": mismatch or {}},
        "trajectory": {"type": "setpoint", "position": target}})
    run = closed_loop.run(scenario)
    assert run.error == ""
    return run.states[-1, :3] - np.array(target)


def test_default_hover_estimator_removes_the_offset_of_a_side_force():
    err = hold("fast", {}, mismatch={"mass": 1.2, "inertia": 1.3})
    assert np.abs(err).max() < 2e-3, err


def test_the_input_model_alone_leaves_an_offset_along_the_side_force():
    err = hold("fast", {"disturbance_model": "input"})
    assert abs(err[1]) > 0.1, err          # measured: 0.3 m along the force


def test_default_ltv_estimator_removes_the_offset_of_a_side_force():
    err = hold("envelope", {})
    assert np.abs(err).max() < 2e-3, err


def test_input_lateral_is_the_input_model_plus_two_world_accelerations():
    model = hover_model(VehicleParams(), 0.02)
    ed, cd = disturbance_matrices(model, "input_lateral")
    ed_in, _ = disturbance_matrices(model, "input")
    ed_acc, _ = disturbance_matrices(model, "acceleration")
    assert disturbance_size(model, "input_lateral") == 6 and cd.shape == (6, 6)
    np.testing.assert_array_equal(ed, np.hstack([ed_in, ed_acc[:, :2]]))
    d_in, d_acc = split_disturbance(np.arange(1.0, 7.0), "input_lateral")
    np.testing.assert_array_equal(d_in, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(d_acc, [5.0, 6.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("angle", [0.0, 0.7, -2.5])
def test_heading_frame_turns_only_the_lateral_pair(angle):
    frame = HeadingFrame().followed(angle, 1e-12)
    d = np.array([0.1, 0.2, 0.3, 0.4, 0.5, -0.6])
    d_h = frame.disturbance_in(d, "input_lateral")
    np.testing.assert_array_equal(d_h[:4], d[:4])
    acc = frame.disturbance_in(np.concatenate([d[4:], np.zeros(4)]), "acceleration")
    np.testing.assert_allclose(d_h[4:], acc[:2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(frame.disturbance_out(d_h, "input_lateral"), d, atol=1e-15)
