"""What ROS tools see of a running graph (reference_node, sim_node, mpc_node as processes):

- /diagnostics: every node reports ``<node>: <task>`` once a second; the simulator is STALE
  until a controller confirms, and a controller whose solves overrun the solver's budget
  (``mpc.time_limit``) reports WARN for them (ERROR beyond the control period);
- /tf and /tf_static: the REP 105 tree map -> quad/odom -> quad/base_link;
- /quad/markers: the body, flown, reference and predicted paths;
- config/rviz/quad_mpc.rviz names only topics (with their display's message type) and frames
  that this graph publishes.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from quad_mpc.ros.qos import LATCHED
from quad_mpc.testing import Proc, ros_context

pytestmark = pytest.mark.multiprocess

RVIZ = Path(__file__).resolve().parents[2] / "config" / "rviz" / "quad_mpc.rviz"
#: The message type each RViz display class subscribes to.
DISPLAY_TYPES = {"rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray",
                 "rviz_default_plugins/Path": "nav_msgs/msg/Path",
                 "rviz_default_plugins/Odometry": "nav_msgs/msg/Odometry"}


@pytest.fixture(scope="module")
def graph():
    seen = {"statuses": [], "edges": set(), "namespaces": set(), "topics": {}}
    with ros_context() as ctx:
        probe = Node("conventions_probe", context=ctx)
        probe.create_subscription(DiagnosticArray, "/diagnostics",
                                  lambda m: seen["statuses"].extend(m.status), 100)
        for topic, qos in (("/tf", 100), ("/tf_static", LATCHED)):
            probe.create_subscription(TFMessage, topic, lambda m: seen["edges"].update(
                (t.header.frame_id, t.child_frame_id) for t in m.transforms), qos)
        probe.create_subscription(MarkerArray, "/quad/markers", lambda m: seen[
            "namespaces"].update(k.ns for k in m.markers), LATCHED)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(probe)

        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
                for name, types in probe.get_topic_names_and_types():
                    seen["topics"].setdefault(name, set()).update(types)

        # 1 us: every solve overruns the budget (lockstep bounds solves by iterations only).
        with Proc("reference_node", ["--ros-args", "-p", "trajectory.type:=circle"]) as ref, \
                Proc("sim_node", ["--ros-args", "-p", "duration:=20.0"]) as sim:
            spin(3.0)   # the simulator waits for a controller: STALE
            with Proc("mpc_node", ["--ros-args", "-p", "mpc.time_limit:=0.000001"]):
                end = time.monotonic() + 120
                while sim.alive() and time.monotonic() < end:
                    spin(0.2)
                seen["sim_code"] = sim.wait(5)
                spin(2.5)   # the period holding the run's last steps, and one more
                seen["sim_output"] = sim.output()
            assert ref.alive()
        probe.destroy_node()
    assert seen["sim_code"] == 0, seen["sim_output"]
    return seen


def test_every_node_reports_and_a_controller_over_budget_warns(graph):
    by_name: dict[str, list[DiagnosticStatus]] = {}
    for s in graph["statuses"]:
        by_name.setdefault(s.name, []).append(s)
    assert {"sim_node: simulation", "sim_node: qos", "mpc_node: controller", "mpc_node: qos",
            "reference_node: reference", "reference_node: qos"} <= set(by_name), set(by_name)
    assert all(s.hardware_id == "quad" for s in graph["statuses"])
    sim_levels = [s.level for s in by_name["sim_node: simulation"]]
    assert sim_levels[0] == DiagnosticStatus.STALE, sim_levels
    over = [s for s in by_name["mpc_node: controller"]
            if s.level in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)]
    assert over and "solve time over budget" in over[0].message, by_name["mpc_node: controller"]
    values = dict((kv.key, kv.value) for kv in over[0].values)
    assert float(values["solve time max [s]"]) > float(values["solve time budget [s]"]) == 1e-6
    ref_status = by_name["reference_node: reference"][-1]
    assert ref_status.level == DiagnosticStatus.OK and "revision 0" in ref_status.message


def test_tf_tree_is_rep105_and_markers_draw_every_part(graph):
    assert graph["edges"] == {("map", "quad/odom"), ("quad/odom", "quad/base_link")}
    assert graph["namespaces"] == {"body", "flown_path", "reference_path", "predicted_path"}


def _frames_and_topics(node, frames: set, topics: list) -> None:
    """Every frame name and (display class, topic) pair of an RViz config subtree."""
    if isinstance(node, list):
        for item in node:
            _frames_and_topics(item, frames, topics)
    elif isinstance(node, dict):
        for key, value in node.items():
            if key in ("Fixed Frame", "Target Frame", "Reference Frame") and \
                    value != "<Fixed Frame>":
                frames.add(value)
            elif key == "Topic" and isinstance(value, dict):
                topics.append((node["Class"], value["Value"]))
            else:
                _frames_and_topics(value, frames, topics)


def test_rviz_config_names_only_published_topics_and_frames(graph):
    config = yaml.safe_load(RVIZ.read_text())
    frames, topics = set(), []
    _frames_and_topics(config, frames, topics)
    assert topics and frames, "nothing found in the RViz config"
    published = {f for edge in graph["edges"] for f in edge}
    assert frames <= published, frames - published
    for display, topic in topics:
        assert DISPLAY_TYPES[display] in graph["topics"].get(topic, set()), (display, topic)
    displays = {d["Class"] for d in config["Visualization Manager"]["Displays"]}
    assert "rviz_default_plugins/TF" in displays
