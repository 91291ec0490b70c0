"""The controller side's state machine."""

import json

from quad_mpc.lockstep import (PROTOCOL_VERSION, Announcement, ControllerSide,
                               ControllerState, Confirmation)


def _run(**kw) -> str:
    base = dict(control_period=0.02, output_period=0.01, mode="lockstep",
                vehicle={"mass": 1.0, "g": 9.81}, run_token=9, control_readers=2)
    base.update(kw)
    return Announcement(**base).to_json()


def test_agree_then_confirm_when_conditions_hold():
    ctl = ControllerSide(0.02, {"mass": 1.0, "g": 9.81})
    assert ctl.state is ControllerState.UNANNOUNCED
    assert ctl.confirmation("/c", True, 5) is None            # nothing announced
    d = ctl.on_announcement(_run(mismatch={"mass": 1.2}))
    assert d.kind == "agreed" and d.mismatch == {"mass": 1.2}
    assert ctl.confirmation("/c", have_reference=False, readers=2) is None
    assert ctl.confirmation("/c", have_reference=True, readers=1) is None
    c = ctl.confirmation("/c", have_reference=True, readers=2)
    assert c == Confirmation("/c", 0.02, 9) and ctl.confirmed
    assert ctl.confirmation("/c", True, 2) is None             # once
    assert ctl.on_announcement(_run()).kind == "again"
    other = ctl.on_announcement(_run(run_token=10))
    assert other.kind == "other_run" and "token 10" in other.message


def test_without_reference():
    ctl = ControllerSide(0.02)
    ctl.on_announcement(_run(control_readers=0))
    assert ctl.confirmation("/c", False, 0, without_reference=True).run_token == 9


def test_refusals_name_both_values():
    ctl = ControllerSide(0.01, {"mass": 2.0})
    d = ctl.on_announcement(_run())
    assert d.kind == "refused" and ctl.state is ControllerState.REFUSED
    assert "simulator 0.02 s, controller mpc.Ts 0.01 s" in d.message
    assert "vehicle.mass: simulator 1.0, controller 2.0" in d.message
    data = json.loads(_run())
    data["protocol_version"] = PROTOCOL_VERSION + 3
    v = ControllerSide(0.02).on_announcement(json.dumps(data))
    assert v.kind == "refused" and f"version {PROTOCOL_VERSION + 3}" in v.message \
        and f"version {PROTOCOL_VERSION}" in v.message
    assert ControllerSide(0.02).on_announcement("nope").kind == "malformed"


def test_inputs_pairing_resend_and_commands():
    ctl = ControllerSide(0.02)
    assert ctl.screen_input(123, 0, 5).kind == "take"           # unannounced: any token
    assert ctl.next_command(0) == (0, 1)                        # token 0 before a run
    ctl.on_announcement(_run(control_readers=0))
    ctl.confirmation("/c", True, 0)
    assert ctl.sequence == 0
    d = ctl.screen_input(4, 0, 7)
    assert d.kind == "foreign" and d.lost == 6
    assert ctl.screen_input(9, 0, 1).kind == "take"
    assert ctl.answer_again(0) is None                          # not answered yet
    assert ctl.screen_input(9, 0, 1).kind == "resent" and ctl.repeats == 1
    assert ctl.next_command(0) == (9, 1)
    ctl.sent(0, b"x")
    assert ctl.answer_again(0) == b"x" and ctl.answer_again(20) is None
    assert ctl.screen_input(9, 20_000_000, 7).lost == 1   # partner numbers up to 5 seen
    assert ctl.screen_input(9, 20_000_000, 0).kind == "take"    # unnumbered (states)
