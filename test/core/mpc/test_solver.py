"""The OSQP wrapper: time limit and run-time settings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quad_mpc.mpc import MpcStatus
from quad_sim.errors import ConfigError

from .support import FAST_OSQP as FAST, Hold, controller

def test_time_limit_is_reported_and_falls_back():
    ctrl = controller(dataclasses.replace(FAST, time_limit=1e-7), deterministic=False)
    res = ctrl.update(0.0, np.zeros(12), Hold((3.0, 2.0, -5.0)))
    assert res.status == MpcStatus.FALLBACK_LQR
    assert "time limit" in res.solver_status
    with pytest.raises(ConfigError):
        controller(FAST).update_solver_settings(time_limit=1.0)
    with pytest.raises(ConfigError):
        controller(FAST).update_solver_settings(no_such_setting=1)
