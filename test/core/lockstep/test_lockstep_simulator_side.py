"""The simulator side's state machine, driven with explicit times."""

import pytest

from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.lockstep import Confirmation, SimState, SimulatorSide, Step
from quad_mpc.stamps import Cause

TS = 20_000_000


def _side(**kw) -> SimulatorSide:
    base = dict(control_period=0.02, output_period=0.01, run_token=77, timeout=1.0,
                resend_period=0.3, on_timeout="stop")
    base.update(kw)
    return SimulatorSide(**base)


def _paired(**kw) -> SimulatorSide:
    sim = _side(**kw)
    assert sim.on_confirmation(Confirmation("/c", 0.02, 77).to_json()).kind == "paired"
    sim.start()
    return sim


def test_confirmation_rules():
    sim = _side()
    assert sim.state is SimState.AWAIT_CONFIRMATION and not sim.confirmed
    assert sim.on_confirmation(Confirmation("/c", 0.01, 77).to_json()).kind == "refused"
    assert sim.on_confirmation(Confirmation("/c", 0.02, 78).to_json()).kind == "foreign"
    assert sim.on_confirmation("{").kind == "malformed"
    v = sim.on_confirmation(Confirmation("/c", 0.02, 77).to_json())
    assert v.kind == "paired" and v.first and sim.controller_node == "/c"
    assert not sim.on_confirmation(Confirmation("/c", 0.02, 77).to_json()).first


def test_version_mismatch_of_this_run_refuses_another_runs_is_ignored():
    sim = _side()
    bad = Confirmation("/c", 0.02, 77, protocol_version=99).to_json()
    v = sim.on_confirmation(bad)
    assert v.kind == "version" and "99" in v.message and "version 1" in v.message
    other = Confirmation("/c", 0.02, 5, protocol_version=99).to_json()
    assert sim.on_confirmation(other).kind == "foreign"


def test_announcement_carries_the_run():
    a = _side(control_readers=2, vehicle={"mass": 1.0}).announcement()
    assert (a.run_token, a.control_readers, a.mode, a.vehicle) == (77, 2, "lockstep",
                                                                  {"mass": 1.0})
    assert _side(lockstep=False, control_readers=2).announcement().control_readers == 0


def test_lockstep_step_apply_and_repeat():
    sim = _paired()
    assert sim.measurement_sent(0, now=10.0) == 1
    assert sim.state is SimState.AWAITING_CONTROL
    assert sim.screen_control(77, 0, 1, "base_frd").kind == "take"
    v = sim.accept_control(0, now=10.004, sim_t_ns=0, sequence=1)
    assert v.kind == "apply" and sim.state is SimState.RUNNING
    assert sim.latencies == [pytest.approx(0.004)]
    # the same answer again (to a re-send): dropped, not a rejection
    assert sim.screen_control(77, 0, 1, "base_frd").kind == "repeat"
    assert sim.repeats == 1 and sim.guard.rejected == 0


def test_foreign_not_awaited_and_wrong_stamp():
    sim = _paired(stamp_tolerance_ns=10 ** 9)
    sim.measurement_sent(0, now=0.0)
    v = sim.screen_control(5, 0, 3, "base_frd")
    assert v.kind == "foreign" and v.lost == 2 and sim.guard.counts["foreign"] == 1
    assert sim.screen_control(77, TS, 1, "base_frd").kind == "take"
    assert sim.accept_control(TS, now=0.1, sim_t_ns=0).cause is Cause.NOT_AWAITED
    sim.accept_control(0, now=0.1, sequence=2)
    # nothing awaited now: a late control is rejected, a safe stop is not
    assert sim.accept_control(TS, now=0.2).cause is Cause.NOT_AWAITED
    sim.screen_control(77, TS, 3, SAFE_STOP_FRAME)
    assert sim.accept_control(TS, now=0.2).kind == "ignored"


def test_resend_then_timeout_stop():
    sim = _paired()
    sim.measurement_sent(0, now=0.0)
    assert sim.tick(0.2) is Step.NONE
    assert sim.tick(0.31) is Step.RESEND
    assert sim.tick(0.4) is Step.NONE
    assert [sim.tick(t) for t in (0.61, 0.92)] == [Step.RESEND, Step.RESEND]
    # past the timeout, but the last re-send is younger than resend_period: not yet
    assert sim.tick(1.05) is Step.NONE
    assert sim.tick(1.23) is Step.STOP_SILENT
    assert sim.state is SimState.ENDED and sim.timeouts == 1 and sim.resent_total == 3


def test_starved_tick_resends_before_timing_out():
    sim = _paired()
    sim.measurement_sent(0, now=0.0)
    assert sim.tick(5.0) is Step.RESEND
    assert sim.tick(5.31) is Step.STOP_SILENT


def test_timeout_hold_goes_on():
    sim = _paired(on_timeout="hold", resend_period=0.0)
    sim.measurement_sent(0, now=0.0)
    assert sim.tick(1.01) is Step.HOLD and sim.state is SimState.RUNNING
    assert sim.tick(2.0) is Step.NONE


def test_presence_and_lost_controller():
    sim = _paired()
    assert sim.controller_absent  # noqa: B018 (method exists)
    sim.measurement_sent(0, now=0.0)
    assert not sim.presence_due(0.1)
    assert sim.presence_due(0.5) and not sim.presence_due(0.6) and sim.presence_due(1.0)
    assert sim.controller_absent() is Step.STOP_LOST and sim.state is SimState.ENDED
    assert sim.controller_absent() is Step.NONE
    hold = _paired(on_timeout="hold")
    assert hold.controller_absent() is Step.LOST
    stopped = _paired()
    stopped.screen_control(77, 0, 1, SAFE_STOP_FRAME)
    assert stopped.controller_absent() is Step.STOPPED
    assert _side().controller_absent() is Step.NONE   # not started


def test_realtime_takes_latest():
    sim = _paired(lockstep=False)
    sim.measurement_sent(0, now=0.0)
    assert sim.awaiting_ns is None and sim.tick(100.0) is Step.NONE
    sim.screen_control(77, 0, 1, "base_frd")
    assert sim.accept_control(0, now=0.01).kind == "latest"


def test_summary():
    sim = _paired()
    assert len(sim.summary()) == 1 and "none rejected" in sim.summary()[0]
    for k, lat in enumerate((0.001, 0.003, 0.002)):
        sim.measurement_sent(k * TS, now=10.0)
        sim.screen_control(77, k * TS, k + 1, "base_frd")
        sim.accept_control(k * TS, now=10.0 + lat, sim_t_ns=k * TS, sequence=k + 1)
    stamps, latency = sim.summary(rejected_controls=4)
    assert "3 accepted" in stamps and "measurements re-sent: 0" in stamps
    assert latency == ("control latency over 3 steps: p50 2.000 ms, max 3.000 ms; lockstep "
                       "timeouts: 0; rejected controls: 4")
