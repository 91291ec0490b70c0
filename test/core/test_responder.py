"""The controller's replies (quad_mpc.responder), driven with a real controller."""

import doctest

import numpy as np
import pytest

from quad_mpc import responder
from quad_mpc.controllers import GuardedController
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.lockstep import ControllerSide
from quad_mpc.modes import ControlMode
from quad_mpc.mpc import MpcResult, MpcStatus
from quad_mpc.pipeline import StepOutput
from quad_mpc.responder import Responder
from quad_mpc.supervision import Supervisor
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

TS = 20_000_000


class Scripted:
    """A controller returning a given command and status (or raising)."""

    disturbance_model = "none"
    measured = tuple(range(6))

    def __init__(self, vehicle, u, status=MpcStatus.OK, raises=None):
        self.vehicle, self.u, self.status, self.raises = vehicle, np.asarray(u, float), \
            status, raises
        self.applied_u = []

    def update(self, t, y, reference):
        if self.raises is not None:
            raise self.raises
        res = MpcResult(u=self.u.copy(), status=self.status, solver_status="ok", iterations=3,
                        solve_time=0.001, cost=float("nan"), fallback=False, clipped=False,
                        predicted_states=np.zeros((4, 12)), predicted_inputs=np.zeros((3, 4)))
        return StepOutput(res, np.zeros(12), np.zeros(0), "none")

    def applied(self, u):
        self.applied_u.append(np.asarray(u, float).copy())

    def reset(self):
        pass


def _make(u=(5.0, 0, 0, 0), path_period_ns=3 * TS, **kw):
    vehicle = VehicleParams()
    sup = Supervisor(vehicle, TS, 30, realtime=False)
    ctrl = Scripted(vehicle, u, **kw)
    return Responder(GuardedController(ctrl), sup, ControllerSide(0.02),
                     path_period_ns=path_period_ns), sup, ctrl


def test_example_runs():
    assert doctest.testmod(responder).failed == 0


def test_control_step_reply_and_counts():
    r, sup, _ = _make()
    reply = r.control(0, np.zeros(6), None)
    assert reply.u.tolist() == [5.0, 0, 0, 0] and reply.frame_id == "base_frd"
    st = reply.status
    assert st["mode_text"] == ControlMode.MPC.text and st["iterations"] == 3
    assert st["cost"] == 0.0 and st["predicted_length"] == 4 and st["fallbacks_total"] == 0
    assert reply.warning == "" and reply.solve_time == 0.001 and sup.last_stamp == 0


def test_mode_override_is_reported():
    r, _, _ = _make()
    assert r.control(0, np.zeros(6), None, ControlMode.STALE_REFERENCE).status["mode"] == \
        int(ControlMode.STALE_REFERENCE)


def test_out_of_bounds_command_is_clipped_and_applied():
    r, sup, ctrl = _make(u=(1e6, 0, 0, 0))
    reply = r.control(0, np.zeros(6), None)
    assert reply.u[0] == sup.upper[0] and ctrl.applied_u[-1][0] == sup.upper[0]


def test_solver_failure_warns_and_counts():
    r, sup, _ = _make(status=MpcStatus.SHIFTED_PLAN)
    reply = r.control(0, np.zeros(6), None)
    assert sup.counters["solver_failures"] == 1 and reply.quiet == "solver"
    assert "1 failures so far" in reply.warning


def test_refused_input_is_answered_with_the_safe_command():
    r, sup, ctrl = _make(raises=ConfigError("bad measurement"))
    reply = r.control(TS, np.zeros(6), None)
    assert reply.u.tolist() == sup.safe_u.tolist() and reply.solve_time is None
    assert reply.status["mode"] == int(ControlMode.INVALID_INPUT)
    assert reply.status["rejected_inputs_total"] == 1 and reply.status["fallbacks_total"] == 1
    assert reply.warning == "controller step rejected (1 so far): bad measurement"
    assert ctrl.applied_u[-1].tolist() == sup.safe_u.tolist()


def test_predicted_path_every_period_and_again_when_stamps_go_back():
    r, _, _ = _make()
    shown = [r.control(k * TS, np.zeros(6), None).predicted is not None for k in range(7)]
    assert shown == [True, False, False, True, False, False, True]
    assert r.control(0, np.zeros(6), None).predicted is not None
    off, _, _ = _make()
    off.publish_path = False
    assert off.control(0, np.zeros(6), None).predicted is None


def test_final_safe_command_has_no_status_and_summary_names_totals():
    r, sup, _ = _make()
    r.control(4 * TS, np.zeros(6), None)
    final = r.stop()
    assert (final.stamp, final.frame_id, final.status) == (5 * TS, SAFE_STOP_FRAME, None)
    assert sup.counters["fallbacks"] == 0
    text = r.summary()
    assert text.startswith("totals: {'solver_failures': 0") and "re-sent measurements " \
        "answered again: 0" in text


@pytest.mark.parametrize("exc", [ValueError("v"), ArithmeticError("a")])
def test_core_errors_do_not_escape(exc):
    """Unguarded, a controller's ValueError or ArithmeticError is a refused input too."""
    r, _, _ = _make()
    r.controller = Scripted(VehicleParams(), (5.0, 0, 0, 0), raises=exc)
    assert r.control(0, np.zeros(6), None).status["mode"] == int(ControlMode.INVALID_INPUT)
