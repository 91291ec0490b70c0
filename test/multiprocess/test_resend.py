"""The lockstep re-send, both halves over DDS: ``sim_node`` publishes an unanswered measurement
again after ``resend_period`` (same stamp, same sequence number) and drops a second copy of a
command it applied; ``mpc_node`` answers a re-sent measurement with the same command without
estimating it twice."""

from __future__ import annotations

import re
import signal

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from quad_mpc.bag import BagReader
from quad_mpc.lockstep import Announcement, Confirmation
from quad_mpc.ros import conversions as cv
from quad_mpc.testing import spin_until
from quad_mpc.testing.faults import FaultInjector
from quad_mpc.ros.qos import DATA, LATCHED, PAIRED_INPUT
from quad_mpc.topics import NAMESPACE, TOPICS
from quad_msgs.msg import ControlInput, Measurement
from quad_sim.params import VehicleParams

pytestmark = pytest.mark.multiprocess

TS_NS = 20_000_000
SILENT = 3 * TS_NS      # the instant the stand-in controller leaves unanswered once


class StandInController:
    """A controller in the start handshake's terms (confirms the announced run, answers each
    measurement with hover thrust) that ignores the first measurement of one instant and
    answers its re-send twice."""

    def __init__(self, ctx) -> None:
        self.node = Node("stand_in_controller", namespace=NAMESPACE, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.hover = VehicleParams().hover_thrust
        self.token = None
        self.sequence = 0
        self.received: list[tuple[int, int]] = []     # (stamp, sequence) of each measurement
        self.pub_ready = self.node.create_publisher(String, TOPICS["controller"], LATCHED)
        self.pub_u = self.node.create_publisher(ControlInput, TOPICS["control"], DATA)
        self.node.create_subscription(Measurement, TOPICS["measurement"], self._on_measurement,
                                      PAIRED_INPUT)
        self.node.create_subscription(String, TOPICS["run_config"], self._on_run_config,
                                      LATCHED)

    def _on_run_config(self, msg: String) -> None:
        self.token = Announcement.from_json(msg.data).run_token
        ready = Confirmation(self.node.get_fully_qualified_name(), TS_NS * 1e-9, self.token)
        self.pub_ready.publish(String(data=ready.to_json()))

    def _on_measurement(self, msg: Measurement) -> None:
        stamp = cv.time_to_ns(msg.header.stamp)
        self.received.append((stamp, msg.sequence))
        if stamp == SILENT and self.received.count((stamp, msg.sequence)) == 1:
            return                               # as if a flood had pushed it out
        self.sequence += 1
        command = cv.control_to_msg([self.hover, 0.0, 0.0, 0.0], stamp, stamp + TS_NS,
                                    self.token, self.sequence)
        copies = 2 if stamp == SILENT else 1      # the re-send answered twice
        for _ in range(copies):
            self.pub_u.publish(command)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def test_sim_node_resends_an_unanswered_measurement_and_drops_a_repeated_answer(tmp_path,
                                                                               ros_graph):
    # resend_period 2 s: far above any answered step's wall time on a loaded machine, so
    # only the silent instant is re-sent
    bag = tmp_path / "bag"
    args = ["--ros-args", "-p", "duration:=0.2", "-p", "resend_period:=2.0",
            "-p", "lockstep_timeout:=30.0", "-p", "on_timeout:=stop",
            "-p", "min_state_subscribers:=1", "-p", "min_measurement_subscribers:=2"]
    rec = ros_graph.start("recorder_node", args=["--ros-args", "-p", f"output_dir:={bag}"])
    sim = ros_graph.start("sim_node", args=args)
    ros_graph.node                              # the graph's context, for the stand-in
    controller = StandInController(ros_graph.context)
    try:
        assert spin_until(controller.executor, lambda: sim.popen.poll() is not None,
                          60.0), sim.output()
    finally:
        controller.close()
    out, err = sim.output()
    assert rec.stop(signal.SIGINT) == 0
    rec_out, rec_err = rec.output()
    assert sim.popen.returncode == 0, out + err
    assert "Traceback" not in out + err
    # the silent instant arrived twice, same number; every other instant once
    silent = [r for r in controller.received if r[0] == SILENT]
    assert len(silent) == 2 and silent[0] == silent[1], controller.received
    others = [r for r in controller.received if r[0] != SILENT]
    assert len(others) == len(set(others)), controller.received
    assert [s for _, s in controller.received] == sorted(s for _, s in controller.received)
    assert "measurement sent again (#1" in out + err
    summary = re.findall(r"measurements re-sent: (\d+), repeated answers dropped: (\d+)",
                         out + err)
    assert summary and summary[-1] == ("1", "1"), out + err
    # the repeated answer is neither a rejection nor a lost command
    assert re.search(r"control stamps: \d+ accepted; none rejected", out + err), out + err
    assert "lost: 0 of the controller's, 0 of foreign senders" in out + err
    # the bag has each measurement and each command once (the re-send and the repeated answer
    # were recorded once), one command per measurement
    stamps = {}
    for m in BagReader(bag).messages([TOPICS["measurement"], TOPICS["control"]]):
        stamps.setdefault(m.topic, []).append(cv.time_to_ns(m.decoded.header.stamp))
    measured, commanded = stamps[TOPICS["measurement"]], stamps[TOPICS["control"]]
    assert measured == sorted(set(measured)) and commanded == sorted(set(commanded)), stamps
    assert SILENT in measured and SILENT in commanded and set(commanded) <= set(measured)
    assert "repeated message(s)" in rec_out + rec_err, rec_out + rec_err


def test_mpc_node_answers_a_resent_measurement_with_the_same_command(ros_graph):
    args = ["--ros-args", "-p", "mode:=lockstep", "-p", "start_without_reference:=true",
            "-p", "publish_predicted_path:=false"]
    proc = ros_graph.start("mpc_node", args=args)
    client = FaultInjector(ros_graph, "resender")
    try:
        assert client.wait_for_mpc_node(), proc.output()
        stamp = client.handshake(0)
        msg = Measurement()
        msg.header.stamp = cv.ns_to_time(stamp)
        msg.header.frame_id = cv.WORLD_NED
        msg.indices = bytes((0, 1, 2, 6, 7, 8))
        msg.values = [0.0] * 6
        msg.sequence = 41
        answers = lambda: [m for _, m in client.controls  # noqa: E731
                           if cv.time_to_ns(m.header.stamp) == stamp]
        statuses = len(client.statuses)
        client.pub_meas.publish(msg)
        assert client.spin_until(lambda: len(answers()) == 1, 30.0), proc.output()
        client.pub_meas.publish(msg)                  # the same again: a re-send
        assert client.spin_until(lambda: len(answers()) == 2, 30.0), proc.output()
        client.spin_for(0.3)
        first, again = answers()
        assert again.sequence == first.sequence
        assert (again.u1, again.u2, again.u3, again.u4) == (first.u1, first.u2,
                                                            first.u3, first.u4)
        # estimated and planned once: one step status for the stamp
        steps = [s for _, s in client.statuses[statuses:]
                 if cv.time_to_ns(s.header.stamp) == stamp]
        assert len(steps) == 1, steps
        msg.sequence = 42                             # a new number: a duplicate stamp
        client.pub_meas.publish(msg)
        client.spin_for(0.5)
        assert len(answers()) == 2
    finally:
        client.close()
    assert proc.stop(signal.SIGINT) == 0
    out, err = proc.output()
    assert "Traceback" not in out + err
    assert "re-sent measurements answered again: 1" in out + err, out + err
    assert "duplicate 1" in out + err, out + err
