"""MpcResult and MpcStatus."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quad_mpc.mpc import MpcResult, MpcStatus

from .support import PAPER, Hold, controller

def test_result_type():
    res = controller(PAPER).update(0.0, np.zeros(12), Hold((0, 0, -1)))
    assert isinstance(res, MpcResult) and isinstance(res.status, MpcStatus)
    assert res.u.shape == (4,) and res.iterations > 0 and res.solve_time > 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.status = MpcStatus.OK
    assert [s.name for s in MpcStatus] == ["OK", "INACCURATE", "NO_REFERENCE",
                                           "SHIFTED_PLAN", "FALLBACK_LQR",
                                           "CONTROLLER_FAULT"]
