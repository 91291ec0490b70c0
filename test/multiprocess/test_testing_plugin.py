"""The pytest plugin quad_mpc.testing against real node processes: readiness on the graph,
topic probes, timeouts that say what was missing. (A failed test's report with the process
logs: test/e2e/test_testing_docs.py, in a pytest run of its own.)"""

from __future__ import annotations

import os
import time

import pytest

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import DATA
from quad_mpc.testing import GraphTimeout
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, MpcStatus

pytestmark = pytest.mark.multiprocess


def hover_measurement(stamp_ns: int) -> Measurement:
    msg = Measurement()
    msg.header.stamp = cv.ns_to_time(stamp_ns)
    msg.header.frame_id = cv.WORLD_NED
    msg.indices = bytes([0, 1, 2, 6, 7, 8])
    msg.values = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    return msg


def test_a_started_node_is_ready_and_answers_its_first_measurement(ros_graph):
    """Once start() returns, mpc_node's endpoints are on the graph; once the test's own
    publisher is matched, the first measurement is answered (none sent in vain)."""
    mpc = ros_graph.start("mpc_node", params={"mode": "lockstep",
                                               "publish_predicted_path": False})
    names = ros_graph.node.get_publisher_names_and_types_by_node("mpc_node", "/quad")
    assert TOPICS["control"] in {n for n, _ in names}
    controls = ros_graph.probe(TOPICS["control"], ControlInput, DATA)
    controls.wait_for_publishers(1)
    pub = ros_graph.publisher(TOPICS["measurement"], Measurement, DATA)
    assert ros_graph.node.count_subscribers(TOPICS["measurement"]) == 1
    pub.publish(hover_measurement(0))
    (u,) = controls.wait(1, timeout=30.0)
    assert cv.time_to_ns(u.header.stamp) == 0 and u.u1 > 0.0
    assert mpc.alive()


def test_a_probe_times_out_saying_what_it_got(ros_graph):
    """mpc_node without measurements sends no command: the probe's timeout says how many
    arrived and how many publishers it was matched with."""
    ros_graph.start("mpc_node", params={"mode": "lockstep", "publish_predicted_path": False})
    probe = ros_graph.probe(TOPICS["control"], ControlInput, DATA)
    probe.wait_for_publishers(1)
    started = time.monotonic()
    with pytest.raises(GraphTimeout, match=r"/quad/control: 0 of 1 message\(s\) within 0.5 s "
                                           r"\(0 in all, 1 matched publisher\(s\)\)"):
        probe.wait(1, timeout=0.5)
    assert time.monotonic() - started < 5.0
    with pytest.raises(GraphTimeout, match="/quad/nowhere: 0 matched publisher"):
        ros_graph.probe("/quad/nowhere", MpcStatus).wait_for_publishers(1, timeout=0.2)


def test_a_node_that_exits_is_reported_at_once(ros_graph):
    name = f"t_exits_{os.getpid()}"       # no other node of that name anywhere
    started = time.monotonic()
    with pytest.raises(GraphTimeout, match=f"{name} exited with code"):
        ros_graph.start("mpc_node", params={"mode": "sideways"},
                        args=["-r", f"__node:={name}"], node=name)
    assert time.monotonic() - started < 30.0
