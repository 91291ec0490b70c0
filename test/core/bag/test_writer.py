"""quad_mpc.bag.writer: write a bag, read it back with ours, mcap, mcap_ros2, rosbags."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from quad_mpc.bag import (BagError, BagReader, BagWriter, message_definition, message_encoder,
                          qos_profile_yaml)
from quad_sim.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]
# quad_msgs from the source tree (no build needed), standard interfaces from the ROS wheels.
PATHS = [str(REPO), sys.prefix]

# Keys (and order) of rosbag2_bagfile_information that Jazzy (metadata version 9) writes.
JAZZY_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
              "topics_with_message_count", "compression_format", "compression_mode",
              "relative_file_paths", "files", "custom_data", "ros_distro"]
JAZZY_TOPIC_KEYS = ["name", "type", "serialization_format", "offered_qos_profiles",
                    "type_description_hash"]
QOS_KEYS = ["history", "depth", "reliability", "durability", "deadline", "lifespan",
            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]

N = 300  # messages per topic
T0 = 1_700_000_000_000_000_000  # log time of the first message [ns]
END = T0 + (N - 1) * 10**7 + 2  # the last message: /quad/state of step N - 1


def pose(i: int) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp.sec = i
    m.header.stamp.nanosec = 7 * i
    m.header.frame_id = "map"
    m.pose.position.x = 0.5 * i
    m.pose.orientation.w = 1.0
    return m


def odom(i: int) -> Odometry:
    m = Odometry()
    m.child_frame_id = "base_link"
    m.twist.twist.linear.y = -0.25 * i
    m.pose.covariance[0] = float(i)
    return m


def quad_state(i: int) -> dict:
    return {"header": {"stamp": {"sec": i // 100, "nanosec": (i % 100) * 10_000_000},
                       "frame_id": "world_ned"},
            "position": {"x": 0.01 * i, "y": -0.02 * i, "z": -4.0},
            "rotor_speeds": [400.0 + i, 401.0, 402.0, 403.0]}


def write_bag(directory: Path, compression: str = "zstd", chunk_size: int = 4096) -> Path:
    enc_state = message_encoder("quad_msgs/msg/QuadState", PATHS)
    enc_status = message_encoder("quad_msgs/msg/MpcStatus", PATHS)
    with BagWriter(directory, compression=compression, chunk_size=chunk_size,
                   metadata_extra={"scenario": "unit"}, search_paths=PATHS) as writer:
        writer.add_topic("/pose", "geometry_msgs/msg/PoseStamped", qos_profile_yaml())
        writer.add_topic("/odom", "nav_msgs/msg/Odometry",
                         qos_profile_yaml("best_effort", depth=5))
        writer.add_topic("/quad/state", "quad_msgs/msg/QuadState")
        writer.add_topic("/quad/mpc/status", "quad_msgs/msg/MpcStatus",
                         qos_profile_yaml(durability="transient_local", depth=1))
        writer.add_metadata("run_config", {"seed": "42", "scenario": "unit"})
        writer.add_attachment("scenario.yaml", b"name: unit\n", "application/yaml")
        for i in range(N):
            t = T0 + i * 10_000_000
            writer.write("/pose", serialize_message(pose(i)), t, t - 5)
            writer.write("/odom", serialize_message(odom(i)), t + 1)
            writer.write("/quad/state", enc_state(quad_state(i)), t + 2)
            if i % 3 == 0:
                writer.write("/quad/mpc/status", enc_status(
                    {"mode": 1, "solver_status": "solved", "solve_time": 1e-3 * i,
                     "disturbance_estimate": [0.1, 0.2, float(i)]}), t + 3)
            if i == N // 2:
                writer.flush()
        assert writer.counts["/quad/mpc/status"] == N // 3
    return directory


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("bags") / "run1")


def check_values(topic: str, k: int, msg) -> None:
    """k-th message of topic has the values written (duck-typed: any decoder's object)."""
    if topic == "/pose":
        assert msg.pose.position.x == 0.5 * k and msg.header.stamp.nanosec == 7 * k
        assert msg.header.frame_id == "map"
    elif topic == "/odom":
        assert msg.twist.twist.linear.y == -0.25 * k and msg.pose.covariance[0] == k
    elif topic == "/quad/state":
        assert msg.position.x == 0.01 * k and msg.position.z == -4.0
        assert list(msg.rotor_speeds) == [400.0 + k, 401.0, 402.0, 403.0]
    else:
        i = 3 * k
        assert msg.solve_time == 1e-3 * i and list(msg.disturbance_estimate)[2] == i
        assert msg.solver_status == "solved" and msg.mode == 1


EXPECTED = {"/pose": N, "/odom": N, "/quad/state": N, "/quad/mpc/status": N // 3}
TYPES = {"/pose": "geometry_msgs/msg/PoseStamped", "/odom": "nav_msgs/msg/Odometry",
         "/quad/state": "quad_msgs/msg/QuadState", "/quad/mpc/status": "quad_msgs/msg/MpcStatus"}


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_our_reader_reads_every_message(tmp_path, compression):
    directory = write_bag(tmp_path / "b", compression)
    for path in (directory, directory / "b_0.mcap"):
        reader = BagReader(path)
        assert not reader.truncated and reader.warnings == []
        assert reader.topics == TYPES and reader.counts == EXPECTED
        assert reader.profile == "ros2" and reader.library.startswith("quad_mpc/")
        assert reader.metadata["run_config"] == {"seed": "42", "scenario": "unit"}
        assert [(a.name, a.media_type, a.data) for a in reader.attachments] == [
            ("scenario.yaml", "application/yaml", b"name: unit\n")]
        seen = {topic: 0 for topic in EXPECTED}
        for message in reader.messages():
            check_values(message.topic, seen[message.topic], message.decoded)
            assert message.type_name == TYPES[message.topic]
            seen[message.topic] += 1
        assert seen == EXPECTED
    assert reader.start_time_ns == T0 and reader.end_time_ns == END
    only = list(reader.messages(["/pose"]))
    assert len(only) == N and only[3].publish_time_ns == T0 + 3 * 10**7 - 5
    # the stored bytes are what rclpy serialized
    assert deserialize_message(only[3].data, PoseStamped) == pose(3)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # mcap_ros2.reader
def test_raw_mcap_reader_validates_crcs_and_decodes(bag):
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    mcap_file = bag / "run1_0.mcap"
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(EXPECTED.values())
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["nav_msgs/msg/Odometry"].encoding == "ros2msg"
        assert schemas["nav_msgs/msg/Odometry"].data.decode() == message_definition(
            "nav_msgs/msg/Odometry", PATHS)
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert yaml.safe_load(next(c for c in summary.channels.values() if c.topic == "/odom")
                              .metadata["offered_qos_profiles"])[0]["reliability"] == \
            "best_effort"
        seen = {topic: 0 for topic in EXPECTED}
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            check_values(channel.topic, seen[channel.topic], decoded)
            seen[channel.topic] += 1
        assert seen == EXPECTED
    # Streaming with CRC validation also checks the data-section CRC.
    with open(mcap_file, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert sum(type(r).__name__ == "Message" for r in records) == sum(EXPECTED.values())

    from mcap_ros2.reader import read_ros2_messages

    assert sum(1 for _ in read_ros2_messages(str(mcap_file))) == sum(EXPECTED.values())


def test_rosbags_reads_the_bag_directory(bag):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    with Reader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        assert {c.topic: c.msgcount for c in reader.connections} == EXPECTED
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos["/quad/state"] == [] and len(qos["/pose"]) == 1
        assert qos["/quad/mpc/status"][0].depth == 1
        seen = {topic: 0 for topic in EXPECTED}
        for connection, _timestamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            check_values(connection.topic, seen[connection.topic], msg)
            seen[connection.topic] += 1
        assert seen == EXPECTED
        assert reader.message_count == sum(EXPECTED.values())


def test_metadata_yaml_matches_rosbag2_jazzy_schema(bag):
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(info) == JAZZY_KEYS
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    assert info["message_count"] == sum(EXPECTED.values())
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == END - T0
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    custom = dict(info["custom_data"])
    span = int(custom.pop("publish_time_duration_ns")), int(custom.pop("publish_time_start_ns"))
    assert custom == {"scenario": "unit", "mcap_chunk_compression": "zstd"}
    assert span == (END - T0 + 5, T0 - 5)     # the publish times' span (/pose: log time - 5)
    assert info["ros_distro"]
    (file_info,) = info["files"]
    assert list(file_info) == ["path", "starting_time", "duration", "message_count"]
    assert file_info["message_count"] == info["message_count"]
    counts = {}
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert list(meta) == JAZZY_TOPIC_KEYS and meta["serialization_format"] == "cdr"
        for profile in meta["offered_qos_profiles"]:
            assert list(profile) == QOS_KEYS
        counts[meta["name"]] = entry["message_count"]
    assert counts == EXPECTED
    pose_meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert pose_meta["type_description_hash"].startswith("RIHS01_")  # from the .json
    # The rosbag2 MCAP plugin's copy inside the file says the same.
    embedded = yaml.safe_load(BagReader(bag).metadata["rosbag2"]["serialized_metadata"])
    assert embedded == info


def test_writer_rejects_bad_use(tmp_path):
    with pytest.raises(ConfigError, match="compression"):
        BagWriter(tmp_path / "a", compression="gzip")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(ConfigError, match="not an empty directory"):
        BagWriter(tmp_path / "full")
    writer = BagWriter(tmp_path / "b")
    writer.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
    assert writer.add_topic("/pose", "geometry_msgs/msg/PoseStamped") == 1
    with pytest.raises(ConfigError, match="already recorded with type"):
        writer.add_topic("/pose", "nav_msgs/msg/Odometry")
    with pytest.raises(ConfigError, match="not valid YAML|YAML list"):
        writer.add_topic("/odom", "nav_msgs/msg/Odometry", "{unclosed")
    with pytest.raises(ConfigError, match="call add_topic first"):
        writer.write("/nope", b"", 0)
    with pytest.raises(ConfigError, match="nanoseconds"):
        writer.write("/pose", serialize_message(pose(1)), 1.5)
    with pytest.raises(ConfigError, match="nanoseconds"):
        writer.write("/pose", serialize_message(pose(1)), -1)
    with pytest.raises(ConfigError, match="str to str"):
        writer.add_metadata("run_config", {"seed": 1})
    writer.write("/pose", serialize_message(pose(1)), np.int64(5))
    writer.close()
    writer.close()  # idempotent
    with pytest.raises(ConfigError, match="closed"):
        writer.write("/pose", serialize_message(pose(1)), 6)
    assert BagReader(tmp_path / "b").counts == {"/pose": 1}


def test_empty_bag_is_valid(tmp_path):
    with BagWriter(tmp_path / "e") as writer:
        writer.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
    reader = BagReader(tmp_path / "e")
    assert reader.topics == {"/pose": "geometry_msgs/msg/PoseStamped"}
    assert reader.counts == {} and list(reader.messages()) == [] and not reader.truncated
    info = yaml.safe_load((tmp_path / "e" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["message_count"] == 0


def test_reader_errors_are_one_line_bag_errors(tmp_path, bag):
    cases = {}
    cases["does not exist"] = tmp_path / "nope"
    (tmp_path / "empty.mcap").write_bytes(b"")
    cases["empty"] = tmp_path / "empty.mcap"
    (tmp_path / "text.mcap").write_text("hello, this is not a bag at all\n")
    cases["not MCAP"] = tmp_path / "text.mcap"
    (tmp_path / "short.mcap").write_bytes(b"\x89MC")
    cases["only 4 bytes"] = tmp_path / "short.mcap"
    (tmp_path / "dir").mkdir()
    cases["contains no .mcap"] = tmp_path / "dir"
    for expected, path in cases.items():
        with pytest.raises(BagError) as info:
            BagReader(path)
        text = str(info.value)
        assert "\n" not in text and str(path) in text
        assert expected.split()[0] in text or expected in text, text


def test_damaged_metadata_yaml_falls_back_to_the_mcap_file(tmp_path, bag):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    (copy / "metadata.yaml").write_text("rosbag2_bagfile_information: [unterminated")
    reader = BagReader(copy)
    assert reader.counts == EXPECTED and not reader.truncated
    assert any("metadata.yaml" in w for w in reader.warnings)


def test_decode_failure_is_a_bag_error(tmp_path):
    with BagWriter(tmp_path / "g") as writer:
        writer.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
        writer.write("/pose", b"\x00\x01\x00\x00\x01", 1)  # too short for a PoseStamped
    (message,) = BagReader(tmp_path / "g").messages()
    with pytest.raises(BagError, match="cannot decode geometry_msgs/msg/PoseStamped"):
        _ = message.decoded


def test_qos_profile_yaml_round_trips_through_rosbags():
    from rosbags.rosbag2.metadata import parse_qos

    text = qos_profile_yaml("best_effort", "transient_local", depth=3)
    (qos,) = parse_qos(yaml.safe_load(io.StringIO(text)))
    assert qos.depth == 3 and qos.reliability.name == "BEST_EFFORT"
    assert qos.durability.name == "TRANSIENT_LOCAL"
    with pytest.raises(ConfigError):
        qos_profile_yaml("sometimes")


def test_each_topics_first_message_is_flushed_at_once_and_timed(tmp_path):
    """With flush_period, a topic's first message is in the file when its write returns (read
    back while the writer is open, as after a SIGKILL), and first_on_disk says how long after
    its reception; later messages wait for the period."""
    import time

    writer = BagWriter(tmp_path / "f", flush_period=3600.0, search_paths=PATHS)
    try:
        for topic in ("/pose", "/other_pose"):
            writer.add_topic(topic, "geometry_msgs/msg/PoseStamped")
        assert writer.first_on_disk == {}
        received = time.monotonic()
        writer.write("/pose", serialize_message(pose(1)), T0, received=received)
        assert BagReader(tmp_path / "f").counts == {"/pose": 1}
        writer.write("/pose", serialize_message(pose(2)), T0 + 1)     # waits for the period
        assert BagReader(tmp_path / "f").counts == {"/pose": 1}
        assert list(writer.first_on_disk) == ["/pose"]
        writer.write("/other_pose", serialize_message(pose(3)), T0 + 2)
        assert BagReader(tmp_path / "f").counts == {"/pose": 2, "/other_pose": 1}
        on_disk = writer.first_on_disk
        assert list(on_disk) == ["/pose", "/other_pose"]
        assert all(0.0 <= s < float("inf") for s in on_disk.values()), on_disk
        assert on_disk["/pose"] <= time.monotonic() - received
    finally:
        writer.close()
    assert writer.first_on_disk == on_disk                # unchanged by later writes/close
