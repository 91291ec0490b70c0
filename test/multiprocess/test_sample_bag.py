"""The committed bags/sample replays against today's controller (re-record it with
``make sample`` when the controller or a node parameter changes).

The bag was recorded on one machine and is replayed on another: OpenBLAS picks its kernels by
CPU features, so the same controller gives inputs that differ in the last bits between machines
(measured: up to 7.2e-12 N between the recording machine and an AMD EPYC with another kernel
set). A changed controller moves the inputs by orders of magnitude more, so the check uses a
tolerance of 1e-9 (N, N m); bit-identical replay on one machine is checked by
``test_replay.py`` on a bag recorded in the same session.
"""

from __future__ import annotations

from pathlib import Path


SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample"

#: Cross-machine tolerance of the replayed inputs [N, N m] (see the module docstring).
MACHINE_TOLERANCE = 1e-9


def test_sample_bag_replays_within_the_cross_machine_tolerance(ros_graph):
    proc = ros_graph.start("replay", args=[str(SAMPLE), "--regression", "--tolerance",
                                           str(MACHINE_TOLERANCE)], ready=False)
    code = ros_graph.wait_for_exit(proc, 240)
    out, err = proc.output()
    assert code == 0, out + err + "\n(bags/sample is stale: re-record it with `make sample`)"
    assert "steps compared" in out and "within 1e-09" in out
