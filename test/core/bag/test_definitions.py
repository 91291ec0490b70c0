"""quad_mpc.bag.definitions: ros2msg definition texts as rosbag2 writes them."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from quad_mpc.bag import DEFINITION_SEPARATOR, message_definition, message_encoder
from quad_sim.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]
PATHS = [str(REPO), sys.prefix]


def sections(text: str) -> list[str]:
    """Type names of the nested definitions, in order."""
    return [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]


# ------------------------------------------------------------------------------ definitions
def test_odometry_definition_has_every_nested_type_once_in_rosbag2_order():
    text = message_definition("nav_msgs/msg/Odometry", [sys.prefix])
    root = (Path(sys.prefix) / "share/nav_msgs/msg/Odometry.msg").read_text()
    assert text.startswith(root)
    # Depth-first over alphabetically sorted field types, each type once (rosbag2's order).
    assert sections(text) == [
        "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
        "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
        "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert text.count("\n" + DEFINITION_SEPARATOR + "MSG: ") == 9
    vector3 = (Path(sys.prefix) / "share/geometry_msgs/msg/Vector3.msg").read_text()
    assert "MSG: geometry_msgs/Vector3\n" + vector3 in text
    assert message_definition("nav_msgs/msg/Odometry", [sys.prefix]) is text  # cached
    assert message_definition("nav_msgs/Odometry", [sys.prefix]) == text


def test_quad_msgs_definitions_from_the_source_tree():
    text = message_definition("quad_msgs/msg/QuadState", PATHS)
    assert text.startswith((REPO / "quad_msgs/msg/QuadState.msg").read_text())
    assert sections(text) == ["geometry_msgs/Vector3", "std_msgs/Header",
                              "builtin_interfaces/Time"]
    status = message_definition("quad_msgs/msg/MpcStatus", PATHS)
    assert "uint8 MODE_MPC = 0" in status
    assert sections(status) == ["std_msgs/Header", "builtin_interfaces/Time"]


def test_definition_with_arrays_constants_defaults_and_header_shorthand(tmp_path):
    msg_dir = tmp_path / "share" / "demo_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Thing.msg").write_text(
        "# a comment line: float64 not_a_field\n"
        "int32 LIMIT=7\n"
        "string NAME = \"x\"\n"
        "Header header\n"
        "builtin_interfaces/Time when\n"
        "Inner[] inners\n"
        "Inner[<=3] few\n"
        "float64[4] fixed\n"
        "uint8[<=10] bounded\n"
        "string<=5 short_name\n"
        "float64 gain 0.5\n"
        "int16[] values\n")
    (msg_dir / "Inner.msg").write_text("geometry_msgs/Point p\nbool flag true\n")
    paths = [str(tmp_path), sys.prefix]
    text = message_definition("demo_msgs/msg/Thing", paths)
    assert sections(text) == ["builtin_interfaces/Time", "demo_msgs/Inner",
                              "geometry_msgs/Point", "std_msgs/Header"]
    # The ROS 1 shorthand is spelled out so every decoder resolves it.
    assert "\nstd_msgs/Header header\n" in text
    encode = message_encoder("demo_msgs/msg/Thing", paths)
    data = encode({"header": {"frame_id": "f"}, "when": {"sec": 4, "nanosec": 5},
                   "inners": [{"p": {"x": 1.0}}, {"flag": False}], "few": [],
                   "fixed": [1.0, 2.0, 3.0, 4.0], "bounded": [9], "short_name": "ab",
                   "values": np.array([4, 5])})
    from mcap_ros2._dynamic import generate_dynamic

    msg = generate_dynamic("demo_msgs/msg/Thing", text)["demo_msgs/msg/Thing"](data)
    assert msg.header.frame_id == "f" and msg.when.nanosec == 5
    assert [i.p.x for i in msg.inners] == [1.0, 0.0]
    assert [i.flag for i in msg.inners] == [True, False]  # default applied
    assert list(msg.fixed) == [1.0, 2.0, 3.0, 4.0] and list(msg.values) == [4, 5]
    assert msg.gain == 0.5 and msg.short_name == "ab"
    # rosbags parses the same text
    from rosbags.typesys import get_types_from_msg

    types = get_types_from_msg(text, "demo_msgs/msg/Thing")
    assert {"demo_msgs/msg/Thing", "demo_msgs/msg/Inner", "std_msgs/msg/Header"} <= set(types)


def test_definition_errors_name_the_problem(tmp_path):
    with pytest.raises(ConfigError, match="no definition of demo_msgs/msg/Missing"):
        message_definition("demo_msgs/msg/Missing", [str(tmp_path)])
    with pytest.raises(ConfigError, match="not of the form"):
        message_definition("not a type")
    msg_dir = tmp_path / "share" / "demo_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Broken.msg").write_text("demo_msgs/Gone g\n")
    with pytest.raises(ConfigError, match="demo_msgs/msg/Gone"):
        message_definition("demo_msgs/msg/Broken", [str(tmp_path)])


# ------------------------------------------------------------------------------ round trip
