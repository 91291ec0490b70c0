"""The safety net: a faulty controller never reaches the plant, the run goes on."""

import math
import time

import numpy as np
import pytest

from quad_mpc.controllers import (GuardedController, SafeController, StateFeedbackController,
                                  make)
from quad_mpc.mpc import MpcStatus
from quad_mpc.modes import ControlMode, mode_of
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

VEHICLE = VehicleParams()
HOVER = [VEHICLE.hover_thrust, 0.0, 0.0, 0.0]


class Faulty(StateFeedbackController):
    """Returns what ``answer`` says: a command, or raises."""

    answer = None

    def control(self, t, x_hat, d_hat, reference):
        value = self.answer(t)
        if isinstance(value, Exception):
            raise value
        return value


def _guarded(answer, budget=None):
    ctl = Faulty(VEHICLE, 0.02)
    ctl.answer = answer
    return GuardedController(ctl, budget=budget)


@pytest.mark.parametrize("bad,reason", [
    (lambda t: [math.nan, 0, 0, 0], "finite"),
    (lambda t: [1.0, 2.0], "shape"),
    (lambda t: "thrust", "command must"),
    (lambda t: ZeroDivisionError("oops"), "ZeroDivisionError: oops"),
])
def test_a_fault_gives_the_safe_command_and_is_counted(bad, reason):
    guard = _guarded(bad)
    out = guard.update(0.0, [0.0] * 6, None)
    assert out.result.u.tolist() == HOVER
    assert out.result.status is MpcStatus.CONTROLLER_FAULT and out.result.fallback
    assert mode_of(out.result.status) is ControlMode.INVALID_INPUT
    assert reason in guard.last_fault and guard.faults == 1
    guard.update(0.02, [0.0] * 6, None)
    assert guard.faults == 2


def test_the_run_goes_on_after_a_fault():
    guard = _guarded(lambda t: RuntimeError("once") if t == 0.02 else [7.0, 0.0, 0.0, 0.0])
    us = [guard.update(k * 0.02, [0.0] * 6, None).result.u[0] for k in range(4)]
    assert us == [7.0, HOVER[0], 7.0, 7.0] and guard.faults == 1


def test_a_refused_measurement_is_raised_not_a_fault():
    guard = _guarded(lambda t: HOVER)
    with pytest.raises(ConfigError, match="finite"):
        guard.update(0.0, [math.nan] * 6, None)
    assert guard.faults == 0


def test_over_budget_is_a_fault_only_in_realtime():
    def slow(t):
        time.sleep(0.03)
        return [6.0, 0.0, 0.0, 0.0]

    assert _guarded(slow).update(0.0, [0.0] * 6, None).result.u[0] == 6.0
    guard = _guarded(slow, budget=0.02)
    out = guard.update(0.0, [0.0] * 6, None)
    assert out.result.u.tolist() == HOVER and "over the control period" in guard.last_fault


def test_the_command_is_clipped_to_the_input_bounds():
    out = _guarded(lambda t: [1e3, -1e3, 0.0, 0.0]).update(0.0, [0.0] * 6, None).result
    lower, upper = VEHICLE.input_bounds()
    assert out.u[0] == upper[0] and out.u[1] == lower[1] and out.clipped


def test_safe_controller_answers_every_step_with_the_safe_command():
    guard = GuardedController(SafeController(VEHICLE, 0.02, "unknown controller 'x'"))
    out = guard.update(0.0, [0.0] * 6, None)
    assert out.result.u.tolist() == HOVER and guard.last_fault == "unknown controller 'x'"


def test_guarded_mpc_gives_the_pipeline_numbers():
    """The guard adds nothing to a healthy controller: same numbers as the bare one."""
    a, b = make("mpc", VEHICLE, 0.02, {"N": 10, "M": 10}), make("mpc", VEHICLE, 0.02,
                                                                  {"N": 10, "M": 10})
    guard = GuardedController(b)
    for k in range(5):
        y = [0.1 * k, 0.0, -0.05 * k, 0.0, 0.0, 0.0]
        np.testing.assert_array_equal(a.update(k * 0.02, y, None).result.u,
                                      guard.update(k * 0.02, y, None).result.u)
