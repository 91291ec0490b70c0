"""quad_mpc.testing.faults against a real mpc_node: docs/guides/testing.md's example, a forged
reference and measurement, and the figures of a clean stop."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from quad_mpc.ros import conversions as cv
from quad_mpc.testing.faults import (HOVER_Y, MEASURED, FaultInjector, check_command,
                                     hover_reference, stop_and_report)

pytestmark = pytest.mark.multiprocess

DOC = Path(__file__).resolve().parents[2] / "docs" / "guides" / "testing.md"


def test_the_documented_example(ros_graph):
    (block,) = re.findall(r"```python\n(# a fault-injection test\n.*?)```", DOC.read_text(),
                          re.S)
    namespace: dict = {}
    exec(compile(block, str(DOC), "exec"), namespace)
    namespace["test_a_bad_reference_is_survived"](ros_graph)


def test_hover_reference_takes_overrides():
    msg = hover_reference(5_000, n=3, dt=0.5, z=-2.0, revision=7)
    assert (cv.time_to_ns(msg.start_time), msg.dt, msg.revision) == (5_000, 0.5, 7)
    assert list(msg.z) == [-2.0] * 3 and list(msg.x) == [0.0] * 3


def test_forged_messages_are_survived_and_the_stop_is_clean(ros_graph):
    mpc = ros_graph.start("mpc_node", params={"mode": "lockstep",
                                               "publish_predicted_path": False})
    injector = FaultInjector(ros_graph)
    try:
        assert injector.wait_for_mpc_node()
        injector.pub_ref.publish(hover_reference(0, n=4, x=[float("nan")] * 4))
        stamp = injector.handshake(0)
        assert stamp > 0 and injector.controls and injector.statuses
        fig = {"commands": 0, "non_finite": 0, "out_of_bounds": 0}
        for _, msg in injector.controls:
            assert np.all(np.isfinite(check_command(msg, fig)))
        assert fig == {"commands": len(injector.controls), "non_finite": 0, "out_of_bounds": 0}
        injector.measurement(stamp, MEASURED[:3], HOVER_Y)      # forged: lengths differ
        injector.spin_for(0.2)
    finally:
        injector.close()
    stop_and_report(mpc, fig)
    assert fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
