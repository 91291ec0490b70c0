"""Targets: reference preview, yaw wrap, hold point, governor, disturbance offset."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mpc.mpc import MpcStatus
from quad_sim.state import PSI

from .support import EXACT, FAST, PAPER, Hold, Jump, controller

def test_reference_preview_times_and_use():
    cfg = dataclasses.replace(PAPER, N=10)
    ref = Hold((0, 0, 0))
    ctrl = controller(cfg)
    ctrl.update(2.0, np.zeros(12), ref)
    np.testing.assert_allclose(ref.times[-1], 2.0 + 0.25 * np.arange(1, 11))
    # A reference jump 1 s ahead (inside the horizon) already changes the first move.
    quiet = controller(cfg).update(0.0, np.zeros(12), Hold((0, 0, 0)))
    ahead = controller(cfg).update(0.0, np.zeros(12), Jump((0, 0, 0), (1, 0, 0), 1.0))
    assert abs(ahead.u[2] - quiet.u[2]) > 1e-4            # pitch moment already moves
    np.testing.assert_allclose(quiet.u, ctrl.model.u_op, atol=1e-4)


def test_yaw_error_is_wrapped_relative_to_the_current_yaw():
    ctrl = controller(PAPER)
    x = np.zeros(12)
    x[PSI] = -math.pi + 0.1
    # The reference is 0.2 rad away through +-pi: turn the short way (negative yaw moment).
    res = ctrl.update(0.0, x, Hold((0, 0, 0), yaw=math.pi - 0.1))
    assert res.u[3] < 0.0
    assert abs(res.predicted_states[-1, PSI] - (-math.pi - 0.1)) < 0.05


def test_no_reference_holds_the_latched_position():
    x = np.zeros(12)
    x[:3] = (1.0, 2.0, -3.0)
    x[PSI] = 0.2
    x[3] = 0.5                           # drifting north
    ctrl = controller(PAPER)
    res = ctrl.update(0.0, x, None)
    assert res.status == MpcStatus.NO_REFERENCE and not res.fallback
    # Identical to an explicit hold at the position and yaw of that moment ...
    same = controller(PAPER).update(0.0, x, Hold((1.0, 2.0, -3.0), 0.2))
    assert same.status == MpcStatus.OK
    np.testing.assert_allclose(res.u, same.u, atol=1e-9)
    # ... and the hold point stays latched while the reference is missing.
    x2 = x.copy()
    x2[0] = 1.5
    res2 = ctrl.update(0.25, x2, None)
    ref = Hold((1.0, 2.0, -3.0), 0.2)
    twin = controller(PAPER)
    twin.update(0.0, x, ref)
    np.testing.assert_allclose(res2.u, twin.update(0.25, x2, ref).u, atol=1e-9)
    assert ctrl.update(0.5, x2, Hold((1.5, 2.0, -3.0), 0.2)).status == MpcStatus.OK


def test_reference_governor_limits_the_previewed_distance():
    far = Hold((100.0, 0.0, 0.0))
    near = Hold((5.0, 0.0, 0.0))
    cfg = dataclasses.replace(FAST, max_reference_distance=5.0)
    a = controller(cfg).update(0.0, np.zeros(12), far)
    b = controller(cfg).update(0.0, np.zeros(12), near)
    np.testing.assert_allclose(a.u, b.u, atol=1e-9)
    off = controller(dataclasses.replace(cfg, max_reference_distance=0.0))
    assert abs(off.update(0.0, np.zeros(12), far).u[2] - a.u[2]) > 1e-3


def test_disturbance_is_compensated_in_steady_state():
    cfg = dataclasses.replace(PAPER, **EXACT)
    ctrl = controller(cfg)
    d = np.array([0.1, 0.1, 0.1, 0.1])
    x = np.zeros(12)
    x[:3] = (3.0, 2.0, -5.0)
    ref = Hold((3.0, 2.0, -5.0))
    for k in range(40):
        res = ctrl.update(0.25 * k, x, ref, d, "input")
    np.testing.assert_allclose(res.u, ctrl.model.u_op - d, atol=1e-6)
