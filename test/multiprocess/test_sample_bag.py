"""The committed bags/sample replays bit-identically against today's controller (re-record it
with ``make sample`` when the controller or a node parameter changes)."""

from __future__ import annotations

from pathlib import Path

from ros_utils import Proc

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"


def test_sample_bag_regression_is_bit_identical():
    with Proc("replay", [str(SAMPLE), "--regression"]) as proc:
        code = proc.wait(240)
        out, err = proc.output()
    assert code == 0, out + err + "\n(bags/sample is stale: re-record it with `make sample`)"
    assert "bit-identical" in out
