"""``lockstep-check`` against a real controller: the shipped ``mpc_node`` meets every
requirement of docs/protocol.md; a controller that never answers a re-sent measurement (test
data) fails that line, and only that line."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from ros_utils import executable

pytestmark = pytest.mark.multiprocess

BROKEN = Path(__file__).parent / "data" / "no_resend_controller.py"
LINES = ("handshake", "stamps answered", "token kept", "re-send answered", "foreign ignored",
         "safe stop", "version mismatch refused")


def _check(*controller: str) -> tuple[int, dict[str, str], str]:
    out = subprocess.run([executable("lockstep-check"), "--steps", "12", "--", *controller],
                         capture_output=True, text=True, timeout=240)
    text = out.stdout + out.stderr
    assert "Traceback" not in text, text
    verdicts = dict((name, verdict) for verdict, name in
                    re.findall(r"^(PASS|FAIL)  ([a-z -]+):", out.stdout, re.M))
    assert tuple(verdicts) == LINES, text
    return out.returncode, verdicts, text


def test_mpc_node_passes_every_requirement():
    code, verdicts, text = _check("mpc_node")
    assert code == 0 and set(verdicts.values()) == {"PASS"}, text
    assert "7 of 7 requirements passed" in text


def test_a_controller_that_ignores_resends_fails_that_line():
    code, verdicts, text = _check(sys.executable, str(BROKEN))
    assert code == 1, text
    assert {n for n, v in verdicts.items() if v == "FAIL"} == {"re-send answered"}, text
    assert "got 0 answer(s)" in text


def test_usage_errors_exit_2(tmp_path):
    out = subprocess.run([executable("lockstep-check")], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    assert out.returncode == 2 and "give the controller after --" in out.stderr
    assert "Traceback" not in out.stderr
    help_ = subprocess.run([executable("lockstep-check"), "--help"], capture_output=True,
                           text=True, timeout=60)
    assert help_.returncode == 0 and "usage" in help_.stdout
