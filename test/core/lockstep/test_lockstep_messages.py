"""The handshake messages: one JSON form, typed fields, the version rule."""

import doctest
import json

import pytest

from quad_mpc.lockstep import (PROTOCOL_VERSION, Announcement, Confirmation, ProtocolError,
                               VersionMismatch, announced_token)
from quad_mpc import closed_loop
from quad_mpc.lockstep import controller, messages, simulator


def _announcement(**kw):
    base = dict(control_period=0.02, output_period=0.001, mode="lockstep",
                vehicle={"mass": 1.2}, mismatch={"mass": 1.1}, duration=2.0,
                run_token=2 ** 64 - 1, control_readers=2)
    base.update(kw)
    return Announcement(**base)


@pytest.mark.parametrize("module", [messages, simulator, controller, closed_loop])
def test_examples_run(module):
    assert doctest.testmod(module).failed == 0


def test_round_trip_and_keys():
    a = _announcement()
    assert Announcement.from_json(a.to_json()) == a
    assert set(json.loads(a.to_json())) == {
        "control_period", "output_period", "mode", "vehicle", "mismatch", "duration",
        "run_token", "control_readers", "protocol_version"}
    c = Confirmation("/ns/mpc_node", 0.02, 12)
    assert Confirmation.from_json(c.to_json().encode()) == c
    assert json.loads(c.to_json())["protocol_version"] == PROTOCOL_VERSION


def test_version_mismatch_names_both_versions():
    data = json.loads(_announcement(run_token=5).to_json())
    data["protocol_version"] = PROTOCOL_VERSION + 1
    with pytest.raises(VersionMismatch) as info:
        Announcement.from_json(json.dumps(data))
    text = str(info.value)
    assert f"version {PROTOCOL_VERSION + 1}" in text and f"version {PROTOCOL_VERSION}" in text
    assert "\n" not in text and info.value.run_token == 5
    del data["protocol_version"]
    with pytest.raises(VersionMismatch, match="no protocol_version"):
        Announcement.from_json(json.dumps(data))
    assert announced_token(json.dumps(data)) == 5


@pytest.mark.parametrize("text, match", [
    ("{", "not JSON"), ("[1]", "JSON object"),
    (json.dumps({"protocol_version": PROTOCOL_VERSION, "node": "/a", "run_token": 1}),
     "lacks the key 'control_period'"),
    (json.dumps({"protocol_version": PROTOCOL_VERSION, "node": "/a", "run_token": 1.5,
                 "control_period": 0.02}), "'run_token' must be an integer"),
    (json.dumps({"protocol_version": PROTOCOL_VERSION, "node": 3, "run_token": 1,
                 "control_period": 0.02}), "'node' must be a string"),
    (json.dumps({"protocol_version": PROTOCOL_VERSION, "node": "/a", "run_token": -1,
                 "control_period": 0.02}), "uint64"),
    (json.dumps({"protocol_version": PROTOCOL_VERSION, "node": "/a", "run_token": 1,
                 "control_period": True}), "must be a number"),
])
def test_malformed_confirmation_is_one_clear_error(text, match):
    with pytest.raises(ProtocolError, match=match):
        Confirmation.from_json(text)
    assert announced_token(text) is None


def test_optional_announcement_keys_default():
    data = json.loads(_announcement().to_json())
    for key in ("mismatch", "duration", "control_readers"):
        del data[key]
    a = Announcement.from_json(json.dumps(data))
    assert (a.mismatch, a.duration, a.control_readers) == ({}, 0.0, 0)
