"""MpcController: set-up and input checks, reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcController
from quad_sim.errors import ConfigError
from quad_sim.state import PHI

from .support import FAST, PAPER, PARAMS, Hold, controller

def test_controller_rejects_inconsistent_setup():
    with pytest.raises(ConfigError, match="differs"):
        controller(PAPER, ts=0.1)
    with pytest.raises(ConfigError, match="output_weights"):
        MpcController(hover_model(PARAMS, 0.25, tracked=(0, 1, 2)), PAPER, PARAMS)
    ctrl = controller(PAPER)
    ref = Hold((0, 0, -1))
    with pytest.raises(ConfigError, match="x_hat"):
        ctrl.update(0.0, np.full(12, np.nan), ref)
    with pytest.raises(ConfigError, match="x_hat"):
        ctrl.update(0.0, np.zeros(11), ref)
    with pytest.raises(ConfigError, match="shape"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(3), "input")
    with pytest.raises(ConfigError, match="needs a disturbance"):
        ctrl.update(0.0, np.zeros(12), ref, None, "input")
    with pytest.raises(ConfigError, match="not detectable"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(6), "output")
    with pytest.raises(ConfigError, match="allowed"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(4), "wind")
    with pytest.raises(ConfigError, match="takes no disturbance"):
        ctrl.update(0.0, np.zeros(12), ref, np.zeros(4), "none")

    class Broken(Hold):
        def sample_many(self, times):
            s = super().sample_many(times)
            s.position = s.position[:-1]
            return s

    with pytest.raises(ConfigError, match="sample_many returned shapes"):
        ctrl.update(0.0, np.zeros(12), Broken((0, 0, 0)))


def test_reset_controller_repeats_a_fresh_one_exactly():
    """reset() must forget everything a run leaves in the solver, OSQP's adapted rho included
    (without restoring it, the inputs of the second pass below differed by 0.047)."""
    def inputs(ctrl):
        ctrl.set_deterministic(True)
        out = []
        for k in range(40):   # a fixed sequence of tilted, offset states (no closed loop)
            x = np.zeros(12)
            x[0], x[2], x[PHI] = 30.0 - 0.5 * k, 5.0, 0.3 * math.sin(k)
            out.append(ctrl.update(k * ctrl.config.Ts, x, Hold((0.0, 0.0, -4.0))).u)
        return np.array(out)

    used = controller(FAST)
    first = inputs(used)
    used.reset()
    again = inputs(used)
    fresh = inputs(controller(FAST))
    assert np.array_equal(first, fresh)        # the sequence itself is deterministic
    assert np.array_equal(again, fresh)
