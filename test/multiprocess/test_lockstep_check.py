"""``lockstep-check`` against a real controller: the shipped ``mpc_node`` meets every
requirement of docs/protocol.md; a controller that never answers a re-sent measurement (test
data) fails that line, and only that line. And the simulator's half of the version rule:
``sim_node`` refuses a confirmation of another protocol version with one error."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from quad_mpc.lockstep import PROTOCOL_VERSION, Announcement, Confirmation
from quad_mpc.ros.process import executable
from quad_mpc.ros.qos import LATCHED
from quad_mpc.testing import spin_until
from quad_mpc.topics import TOPICS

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


def test_sim_node_refuses_a_confirmation_of_another_version(ros_graph):
    sim = ros_graph.start("sim_node", args=["--ros-args", "-p", "duration:=0.2"])
    node = Node("old_controller", namespace="/quad", context=ros_graph.context)
    executor = SingleThreadedExecutor(context=ros_graph.context)
    executor.add_node(node)
    announced = []
    node.create_subscription(String, TOPICS["run_config"],
                             lambda m: announced.append(m.data), LATCHED)
    pub = node.create_publisher(String, TOPICS["controller"], LATCHED)
    try:
        assert spin_until(executor, lambda: announced, 60.0), sim.output()
        token = Announcement.from_json(announced[0]).run_token
        pub.publish(String(data=Confirmation(
            "/quad/old_controller", 0.02, token,
            protocol_version=PROTOCOL_VERSION + 1).to_json()))
        assert spin_until(executor, lambda: sim.popen.poll() is not None, 60.0)
    finally:
        executor.shutdown()
        node.destroy_node()
    out, err = sim.output()
    assert sim.popen.returncode == 2, out + err
    lines = [ln for ln in (out + err).splitlines() if "protocol version" in ln]
    assert len(lines) == 1 and f"version {PROTOCOL_VERSION + 1}" in lines[0] \
        and f"speaks version {PROTOCOL_VERSION}" in lines[0], out + err
    assert "Traceback" not in out + err
