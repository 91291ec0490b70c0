"""The tf2_msgs the workspace builds is the type a full ROS 2 Jazzy install has.

Where no tf2_msgs is installed, scripts/bootstrap.sh builds ``tf2_msgs/`` (upstream's package
name and ``TFMessage.msg``, ros2/geometry2 branch jazzy). A subscriber on a full install matches
a publisher only if the type name and the RIHS01 type hash agree, so both are checked, as the
generated type description says them and as a publisher announces them on the DDS graph.

:data:`JAZZY_TFMESSAGE_HASH` is the hash a Jazzy install's ``/tf`` publishers announce
(``ros2 topic info -v /tf``), as recorded independently in public ROS 2 wire-protocol clients;
it depends only on the definition (names, field types, nested types), never on comments.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: RIHS01 hash of tf2_msgs/msg/TFMessage on ROS 2 Jazzy.
JAZZY_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
#: The upstream definition (geometry2 jazzy, tf2_msgs/msg/TFMessage.msg), one line.
UPSTREAM_DEFINITION = "geometry_msgs/TransformStamped[] transforms\n"


def _installed_share() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("tf2_msgs"))


def test_workspace_definition_is_upstreams():
    assert (ROOT / "tf2_msgs" / "msg" / "TFMessage.msg").read_text() == UPSTREAM_DEFINITION
    assert sorted(p.name for p in (ROOT / "tf2_msgs" / "msg").iterdir()) == ["TFMessage.msg"]


def test_name_and_fields():
    from tf2_msgs.msg import TFMessage

    assert TFMessage.get_fields_and_field_types() == {
        "transforms": "sequence<geometry_msgs/TransformStamped>"}
    description = json.loads((_installed_share() / "msg" / "TFMessage.json").read_text())
    fields = description["type_description_msg"]["type_description"]
    assert fields["type_name"] == "tf2_msgs/msg/TFMessage"
    assert [(f["name"], f["type"]["nested_type_name"]) for f in fields["fields"]] == [
        ("transforms", "geometry_msgs/msg/TransformStamped")]


def test_generated_type_hash_is_jazzys():
    from quad_mpc.bag.definitions import type_description_hash

    assert type_description_hash("tf2_msgs/msg/TFMessage") == JAZZY_TFMESSAGE_HASH


def test_announced_type_hash_is_jazzys():
    """What a remote subscriber compares: the type and hash a publisher announces."""
    import rclpy
    from rclpy.node import Node
    from tf2_msgs.msg import TFMessage

    rclpy.init()
    try:
        node = Node("tf2_msgs_hash_probe")
        node.create_publisher(TFMessage, "/tf", 10)
        infos = node.get_publishers_info_by_topic("/tf")
        assert [i.topic_type for i in infos] == ["tf2_msgs/msg/TFMessage"]
        assert str(infos[0].topic_type_hash) == JAZZY_TFMESSAGE_HASH
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_an_installed_tf2_msgs_is_used_instead(tmp_path):
    """scripts/bootstrap.sh skips the workspace's tf2_msgs where this finds one: a prefix on
    AMENT_PREFIX_PATH listing it (a full install's /opt/ros/jazzy), never this workspace's."""
    import os
    import subprocess

    def found(ament_prefix_path: str) -> str:
        env = {**os.environ, "AMENT_PREFIX_PATH": ament_prefix_path}
        env.pop("PYTHONPATH", None)   # not importable from elsewhere either
        return subprocess.run([str(ROOT / "scripts" / "installed_elsewhere.sh"), "tf2_msgs"],
                              env=env, capture_output=True, text=True, check=True).stdout.strip()

    index = tmp_path / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "tf2_msgs").touch()
    assert found(f"{ROOT / 'install' / 'tf2_msgs'}:{tmp_path}") == str(tmp_path)
    assert found(str(ROOT / "install" / "tf2_msgs")) == ""
    assert "--packages-skip tf2_msgs" in (ROOT / "scripts" / "bootstrap.sh").read_text()


if __name__ == "__main__":   # pragma: no cover
    pytest.main([__file__, "-q"])
