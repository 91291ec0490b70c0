"""recorder_node as a separate process: a real multi-process run recorded losslessly and read
back by three independent readers, clean close on SIGINT/SIGTERM, a SIGKILL leaves a readable
bag, topics of unknown type are discovered, drops are detected from stamp gaps."""

from __future__ import annotations

import contextlib
import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.duration import Duration
from std_msgs.msg import String

from quad_mpc.lockstep import Announcement
from quad_mpc.ros import conversions as cv
from quad_mpc.bag import BagReader, recover
from quad_mpc.ros.nodes.recorder_node import parse_first_on_disk
from quad_mpc.ros.qos import DATA
from quad_msgs.msg import QuadState
from quad_mpc.ros.process import NodeProcess
from quad_mpc.testing import RosGraph

pytestmark = pytest.mark.multiprocess

DURATION = 2.0
N_STATES = round(DURATION / 0.01) + 1      # output grid 10 ms, t = 0 .. 2.0 s
N_MEASUREMENTS = round(DURATION / 0.02)    # control instants 0 .. 1.98 s
SCENARIO = "name: recorder_test\ntrajectory: {type: hover}\nseed: 7\n"


def params_file(directory: Path, name: str, params: dict) -> str:
    path = directory / f"{name}.params.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return str(path)


def recorder(graph: RosGraph, directory: Path, ready: bool = True,
             **params) -> NodeProcess:
    """recorder_node with ``params`` on ``graph`` (``ready``: once on the graph)."""
    return graph.start("recorder_node", args=["--ros-args", "--params-file",
                                              params_file(directory, "recorder", params)],
                       ready=ready)


def stop_timed(proc: NodeProcess, sig: int) -> tuple[int, float]:
    t0 = time.monotonic()
    code = proc.stop(sig, timeout=10)
    return code, time.monotonic() - t0


# ------------------------------------------------------------------------ a real run
@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """recorder_node + mpc_node + sim_node (2 s lockstep run), stopped like an orchestrator."""
    d = tmp_path_factory.mktemp("recorded_run")
    (d / "scenario.yaml").write_text(SCENARIO)
    mpc_params = {"wait_for_reference": False, "start_without_reference": True}
    run_config = {"scenario": {"name": "recorder_test"}, "seed": 7, "mpc_node": mpc_params,
                  "sim_node": {"duration": DURATION}}
    rec_params = {"output_dir": str(d / "bag"), "run_config": json.dumps(run_config),
                  "scenario_file": str(d / "scenario.yaml")}
    with RosGraph(d / "logs", node_name="test_graph_probe") as graph:
        rec = graph.start("recorder_node", args=["--ros-args", "--params-file",
                                                 params_file(d, "recorder", rec_params)])
        mpc = graph.start("mpc_node", args=["--ros-args", "--params-file",
                                            params_file(d, "mpc", mpc_params)])
        graph.wait_for_subscribers({"/quad/measurement": {"mpc_node", "recorder_node"},
                                    "/quad/state": {"recorder_node"},
                                    "/quad/control": {"recorder_node"}})
        sim = graph.start("sim_node", args=["--ros-args", "-p", f"duration:={DURATION}",
                                            "-p", "min_state_subscribers:=1",
                                            "-p", "start_delay:=1.0"])
        codes = {"sim_node": sim.wait(60)}
        codes["mpc_node"] = mpc.stop(signal.SIGINT)
        codes["recorder_node"], stop_time = stop_timed(rec, signal.SIGINT)
        logs = {p.name: "\n".join(p.output()) for p in (rec, mpc, sim)}
    return {"bag": d / "bag", "scenario": d / "scenario.yaml", "codes": codes,
            "stop_time": stop_time, "logs": logs, "run_config": run_config}


def test_every_node_exits_cleanly_and_the_recorder_within_2s(run):
    assert run["codes"] == {"sim_node": 0, "mpc_node": 0, "recorder_node": 0}, run["logs"]
    assert run["stop_time"] < 2.5, run["stop_time"]
    print(f"recorder: SIGINT to exit {run['stop_time']:.3f} s")
    for log in run["logs"].values():
        assert "Traceback" not in log


def test_nothing_lost_and_our_reader_decodes_everything(run):
    reader = BagReader(run["bag"])
    assert not reader.truncated and reader.warnings == []
    counts = reader.counts
    assert counts["/quad/state"] == N_STATES == 201
    assert counts["/quad/measurement"] == N_MEASUREMENTS == 100
    assert counts["/clock"] == N_STATES and counts["/quad/odom"] == N_STATES
    assert counts["/tf"] == N_STATES and counts["/tf_static"] == 1   # recorded by default
    assert counts["/quad/markers"] >= 3 and counts["/diagnostics"] >= 1
    # one answer per measurement plus the controller's final safe command
    assert counts["/quad/control"] == N_MEASUREMENTS + 1
    assert counts["/quad/mpc/status"] == N_MEASUREMENTS
    stamps = {topic: [] for topic in counts}
    last_receive = 0
    for message in reader.messages():
        msg = message.decoded
        if message.topic in ("/quad/run_config", "/quad/controller_ready"):
            continue   # the start handshake (JSON text, no stamp)
        if message.topic == "/quad/markers":
            stamps.setdefault("marker namespaces", []).extend(m.ns for m in msg.markers)
            continue
        if message.topic in ("/tf", "/tf_static"):
            (transform,) = msg.transforms
            stamp = transform.header.stamp
        else:
            stamp = msg.clock if message.topic == "/clock" else msg.header.stamp
        stamps[message.topic].append(stamp.sec * 10**9 + stamp.nanosec)
        # publish_time: the wall-clock reception time, in reception (= file) order
        assert message.publish_time_ns >= last_receive
        last_receive = message.publish_time_ns
    np.testing.assert_array_equal(stamps["/quad/state"], np.arange(N_STATES) * 10**7)
    np.testing.assert_array_equal(stamps["/quad/measurement"],
                                  np.arange(N_MEASUREMENTS) * 2 * 10**7)
    np.testing.assert_array_equal(stamps["/tf"], stamps["/quad/odom"])
    # (no reference_node in this graph: no reference_path)
    assert set(stamps["marker namespaces"]) == {"body", "flown_path", "predicted_path"}
    assert stamps["/tf_static"] == [0]
    assert reader.topics["/quad/state"] == "quad_msgs/msg/QuadState"
    assert reader.topics["/clock"] == "rosgraph_msgs/msg/Clock"


def test_the_tf_tree_is_rep105_and_places_the_body_as_the_odometry_does(run):
    """map -> quad/odom (static, identity) -> quad/base_link, the pose of /quad/odom."""
    reader = BagReader(run["bag"])
    odom, tf, static = {}, {}, []
    for m in reader.messages(topics=["/quad/odom", "/tf", "/tf_static"]):
        msg = m.decoded
        if m.topic == "/quad/odom":
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            odom[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (p.x, p.y, p.z, q.x, q.y,
                                                                      q.z, q.w)
        else:
            (t,) = msg.transforms
            edge = (t.header.frame_id, t.child_frame_id)
            tr, ro = t.transform.translation, t.transform.rotation
            pose = (tr.x, tr.y, tr.z, ro.x, ro.y, ro.z, ro.w)
            if m.topic == "/tf_static":
                static.append((edge, pose))
            else:
                assert edge == ("quad/odom", "quad/base_link")
                tf[(t.header.stamp.sec, t.header.stamp.nanosec)] = pose
    assert static == [(("map", "quad/odom"), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))]
    assert tf.keys() == odom.keys() and len(tf) == N_STATES
    np.testing.assert_allclose(np.array(list(tf.values())), np.array(list(odom.values())),
                               atol=1e-15)


def test_the_bag_is_in_simulated_time_and_keeps_its_order(run):
    """Log times are the simulated times: the run's span is its simulated duration (to one
    control period), each stamped message is logged at its stamp, the latched reference
    (received before the first /clock) at 0, and sorting by log time keeps every topic's
    reception order. Wall-clock reception times remain as publish times."""
    reader = BagReader(run["bag"])
    messages = list(reader.messages())
    logs = [m.log_time_ns for m in messages]
    assert min(logs) == 0
    assert abs((max(logs) - min(logs)) * 1e-9 - DURATION) <= 0.02, (min(logs), max(logs))
    assert reader.start_time_ns == 0 and reader.end_time_ns == max(logs)
    per_topic: dict[str, list] = {}
    for m in messages:
        per_topic.setdefault(m.topic, []).append(m)
        if m.topic in ("/quad/state", "/quad/measurement", "/clock", "/quad/odom",
                       "/quad/mpc/status"):
            msg = m.decoded
            stamp = msg.clock if m.topic == "/clock" else msg.header.stamp
            assert m.log_time_ns == stamp.sec * 10**9 + stamp.nanosec, m
    for topic, items in per_topic.items():
        assert [m.log_time_ns for m in items] == sorted(m.log_time_ns for m in items), topic
    wall = [m.publish_time_ns for m in messages]
    assert max(wall) - min(wall) > 0 and min(wall) > 10**18      # epoch nanoseconds
    info = yaml.safe_load((run["bag"] / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == max(logs)
    assert int(info["custom_data"]["publish_time_duration_ns"]) == max(wall) - min(wall)
    # python mcap's indexed reader in log-time order: every topic in its reception order
    from mcap.reader import make_reader

    with open(reader.files[0], "rb") as f:
        seqs: dict[str, list[int]] = {}
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            seqs.setdefault(channel.topic, []).append(message.sequence)
    assert all(seq == sorted(seq) for seq in seqs.values()), seqs


def test_rosbags_decodes_everything_with_the_bags_own_definitions(run):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    with Reader(run["bag"]) as reader:
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        seen: dict[str, int] = {}
        for connection, _t, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            assert msg is not None
            seen[connection.topic] = seen.get(connection.topic, 0) + 1
        assert seen == BagReader(run["bag"]).counts
        assert {c.topic: c.msgcount for c in reader.connections} == seen
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos["/quad/control"][0].depth == DATA.depth


def test_mcap_reader_decodes_everything(run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = run["bag"].glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = sum(1 for _ in reader.iter_decoded_messages())
        summary = reader.get_summary()
    assert n == BagReader(run["bag"]).message_count
    assert summary.statistics.message_count == n


def test_metadata_yaml_run_config_and_attachment(run):
    info = yaml.safe_load((run["bag"] / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    assert counts == BagReader(run["bag"]).counts
    assert info["message_count"] == sum(counts.values())
    reader = BagReader(run["bag"])
    record = reader.metadata["run_config"]
    for key, value in run["run_config"].items():
        assert json.loads(record[key]) == value
    revision = json.loads(record["git_revision"])
    assert revision == "unknown" or len(revision) == 40
    assert json.loads(record["package_version"])
    assert json.loads(record["recorder_node"])["compression"] == "zstd"
    (attachment,) = reader.attachments
    assert attachment.name == "scenario.yaml"
    assert attachment.data == run["scenario"].read_bytes()


def test_recorder_logs_counts_and_no_drop_warning(run):
    log = run["logs"]["recorder_node"]
    assert f"/quad/state: {N_STATES}" in log and f"/quad/measurement: {N_MEASUREMENTS}" in log
    assert "missing" not in log and "overflow" not in log


def test_recorder_measures_when_each_topics_first_message_was_on_disk(run):
    """Self-measured: callback start -> write + flush returned, for every recorded topic's
    first message, logged at once and kept in the metadata record 'recording' (no bound
    here: bench/reliability.py --only kills prints the figures under load)."""
    log = run["logs"]["recorder_node"]
    logged = parse_first_on_disk(log)
    stored = json.loads(BagReader(run["bag"]).metadata["recording"]["first_on_disk_s"])
    assert set(logged) == set(stored) == set(BagReader(run["bag"]).counts), log
    assert all(s >= 0.0 for s in stored.values()), stored
    cpu = parse_first_on_disk(log, cpu=True)     # the callback's CPU time beside it
    assert set(cpu) == set(stored) and all(c >= 0.0 for c in cpu.values()), log
    assert all(abs(logged[t] - stored[t]) < 1e-5 for t in stored), (logged, stored)
    assert "first messages on disk (write + flush to the OS page cache)" in log
    print("first messages on disk after their arrival [s]:", stored)


# ------------------------------------------------------------------------ other endings
@contextlib.contextmanager
def publisher_node(graph: RosGraph, extra_topics=()):
    """The test's node on ``graph`` publishing /quad/state (and ``extra_topics`` as
    std_msgs/String); the graph, on the test's own domain, is closed after the test."""
    node = graph.node
    pubs = [node.create_publisher(QuadState, "/quad/state", DATA)]
    pubs += [node.create_publisher(String, t, DATA) for t in extra_topics]
    yield node, pubs


def recorder_listens(node, topics, timeout: float = 20.0) -> bool:
    """True once recorder_node (not just anybody) subscribes to every topic."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all("recorder_node" in {i.node_name for i in node.get_subscriptions_info_by_topic(t)}
               for t in topics):
            return True
        time.sleep(0.02)
    return False


def test_sigterm_closes_the_bag_discovers_types_and_reports_stamp_gaps(tmp_path, ros_graph):
    """A topic of unknown type is found in the graph; a skipped stamp is reported."""
    bag = tmp_path / "bag"
    stamps = [k * 10**7 for k in range(60) if k != 30]      # one state "lost" at k = 30
    with recorder(ros_graph, tmp_path, output_dir=str(bag),
                  topics=["/quad/state", "/test/chatter"], discovery_period=0.1) as rec, \
            publisher_node(ros_graph, ["/test/chatter"]) as (node, pubs):
        pub, chatter = pubs
        assert recorder_listens(node, ["/quad/state", "/test/chatter"]), rec.output()
        assert _wait_for(lambda: pub.get_subscription_count() and
                         chatter.get_subscription_count(), 20.0)
        for i, stamp in enumerate(stamps):
            pub.publish(cv.state_to_msg(np.full(12, i * 0.1), stamp))
            if i % 6 == 0:
                chatter.publish(String(data=f"m{i}"))
        assert pub.wait_for_all_acked(Duration(seconds=5.0))
        assert chatter.wait_for_all_acked(Duration(seconds=5.0))
        code, elapsed = stop_timed(rec, signal.SIGTERM)
        out, err = rec.output()
    assert code == 0 and elapsed < 2.5, err
    assert "Traceback" not in out + err
    reader = BagReader(bag)
    assert not reader.truncated
    assert reader.topics == {"/quad/state": "quad_msgs/msg/QuadState",
                             "/test/chatter": "std_msgs/msg/String"}
    assert reader.counts == {"/quad/state": len(stamps), "/test/chatter": 10}
    got = [cv.time_to_ns(m.decoded.header.stamp) for m in reader.messages("/quad/state")]
    assert got == stamps
    assert [m.decoded.data for m in reader.messages("/test/chatter")] == [
        f"m{i}" for i in range(0, len(stamps), 6)]
    assert "/quad/state: 1 message(s) missing" in out + err
    assert (bag / "metadata.yaml").is_file()


def test_gap_statistics_count_per_run_token(tmp_path, ros_graph):
    """A foreign publisher (stamps 10 s ahead) and a replayed earlier run (another token,
    stamps from 0) on /quad/state: the run's stream, announced on /quad/run_config, has one
    gap; the other tokens' messages are counted apart. Before, the recorder reported the
    foreign stamps as hundreds of the run's messages missing."""
    from quad_mpc.ros.qos import LATCHED

    run, foreign, earlier = 0xABCDEF, 12345, 999
    bag = tmp_path / "bag"
    with recorder(ros_graph, tmp_path, output_dir=str(bag),
                  topics=["/quad/state", "/quad/run_config"]) as rec, \
            publisher_node(ros_graph) as (node, pubs):
        (pub,) = pubs
        announce = node.create_publisher(String, "/quad/run_config", LATCHED)
        assert recorder_listens(node, ["/quad/state", "/quad/run_config"]), rec.output()
        assert _wait_for(lambda: pub.get_subscription_count() and
                         announce.get_subscription_count(), 20.0)
        announce.publish(String(data=Announcement(0.02, 0.01, "lockstep",
                                                  run_token=run).to_json()))
        x = np.zeros(12)
        for k in range(100):
            if k != 40:                                   # the run's one lost state
                pub.publish(cv.state_to_msg(x, k * 10**7, run_token=run))
            if k % 5 == 0:
                pub.publish(cv.state_to_msg(x, 10 * 10**9 + k * 10**7, run_token=foreign))
            if k % 2 == 0:
                pub.publish(cv.state_to_msg(x, k * 10**7, run_token=earlier))
        assert pub.wait_for_all_acked(Duration(seconds=5.0))
        assert announce.wait_for_all_acked(Duration(seconds=5.0))
        code, _ = stop_timed(rec, signal.SIGTERM)
        out, err = rec.output()
    log = out + err
    assert code == 0 and "Traceback" not in log, log
    assert BagReader(bag).counts["/quad/state"] == 99 + 20 + 50     # all recorded
    assert "/quad/state: 1 message(s) missing" in log, log
    assert f"/quad/state: 70 message(s) of 2 other run token(s) than the run's ({run})" in log


def _wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return bool(predicate())


def _on_disk(bag: Path) -> int:
    """Messages a reader finds in the (unclosed) bag right now."""
    try:
        return BagReader(bag).message_count
    except Exception:  # noqa: BLE001 - not even the header written yet
        return 0


def test_sigkill_leaves_a_bag_readable_up_to_the_last_flushed_chunk(tmp_path, ros_graph):
    """Messages reach the file by themselves (time-based chunks, no stop needed); a SIGKILLed
    recorder's bag is refused by nobody once reindexed, by ``recorder_node --reindex``."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "bag"
    n = 80
    with recorder(ros_graph, tmp_path, output_dir=str(bag), topics=["/quad/state"],
                  flush_period=0.1, run_config="seed: 3") as rec, \
            publisher_node(ros_graph) as (node, (pub,)):
        assert recorder_listens(node, ["/quad/state"]), rec.output()
        assert _wait_for(pub.get_subscription_count, 20.0)
        for k in range(n):
            pub.publish(cv.state_to_msg(np.zeros(12), k * 10**7))
        assert pub.wait_for_all_acked(Duration(seconds=5.0))
        # on disk without a stop or a further message (the speed is bench/faults' figure)
        assert _wait_for(lambda: _on_disk(bag) == n, 30.0), _on_disk(bag)
        code = rec.stop(signal.SIGKILL)
        log = "\n".join(rec.output())
    assert code == -signal.SIGKILL
    # logged when the first message was flushed, so a SIGKILL leaves it (the figure under
    # load is bench/reliability.py --only kills')
    on_disk = parse_first_on_disk(log)
    assert list(on_disk) == ["/quad/state"] and on_disk["/quad/state"] >= 0.0, log
    assert not (bag / "metadata.yaml").exists()
    reader = BagReader(bag)
    assert reader.truncated                        # no summary/footer: killed mid-file
    assert reader.counts == {"/quad/state": n}     # ... but every flushed chunk is there
    assert json.loads(reader.metadata["run_config"]["seed"]) == 3
    summary = recover(bag, tmp_path / "recovered")
    assert summary["messages"] == n
    fixed = BagReader(tmp_path / "recovered")
    assert not fixed.truncated and fixed.counts == {"/quad/state": n}
    # in place, as `ros2 bag reindex` does: then rosbags and python mcap's indexed reader
    # (they need metadata.yaml and the summary) read it
    rei = ros_graph.start("recorder_node", args=["--reindex", str(bag)], ready=False)
    assert rei.wait(60) == 0, rei.output()
    assert json.loads(rei.output()[0])["messages"] == n      # python -m quad_mpc.bag's summary
    assert BagReader(bag).counts == {"/quad/state": n} and not BagReader(bag).truncated
    with Reader(bag) as rb:
        assert sum(1 for _ in rb.messages()) == n
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        mcap_reader = make_reader(f)
        assert mcap_reader.get_summary().statistics.message_count == n
        assert sum(1 for _ in mcap_reader.iter_messages()) == n


def test_reindex_refuses_a_bag_being_recorded(tmp_path, ros_graph):
    bag = tmp_path / "bag"
    with recorder(ros_graph, tmp_path, output_dir=str(bag), topics=["/quad/state"]) as rec:
        assert _wait_for(lambda: any(bag.glob("*.mcap")), 30.0), rec.output()
        rei = ros_graph.start("recorder_node", args=["--reindex", str(bag)], ready=False)
        assert rei.wait(60) == 2
        assert "still being recorded" in rei.output()[1]
        assert rec.alive()
        assert rec.stop(signal.SIGINT) == 0
    assert (bag / "metadata.yaml").is_file()


def test_stop_after_idle_ends_the_recording_by_itself(tmp_path, ros_graph):
    bag = tmp_path / "bag"
    with recorder(ros_graph, tmp_path, output_dir=str(bag), topics=["/quad/state"],
                  stop_after_idle=0.5) as rec, publisher_node(ros_graph) as (node, (pub,)):
        assert recorder_listens(node, ["/quad/state"]), rec.output()
        assert _wait_for(pub.get_subscription_count, 20.0)
        time.sleep(0.8)                     # idle before the first message does not count
        assert rec.popen.poll() is None
        for k in range(10):
            pub.publish(cv.state_to_msg(np.zeros(12), k * 10**7))
        code = rec.wait(15)
        out, err = rec.output()
    assert code == 0, err
    assert "no message for 0.5 s: stopping" in out + err
    reader = BagReader(bag)
    assert not reader.truncated and reader.counts == {"/quad/state": 10}


def test_bad_parameters_fail_with_one_line(tmp_path, ros_graph):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    cases = [({"output_dir": str(tmp_path / "taken")}, "already exists"),
             ({"output_dir": str(tmp_path / "b1"), "compression": "gzip"}, "compression"),
             ({"output_dir": str(tmp_path / "b2"), "run_config": "[1, 2]"},
              "run_config must be a mapping"),
             ({"output_dir": str(tmp_path / "b3"), "time_axis": "wall"}, "time_axis")]
    procs = []
    for i, (params, _) in enumerate(cases):   # in parallel: each start costs ~1 s
        sub = tmp_path / f"case{i}"
        sub.mkdir()
        procs.append(recorder(ros_graph, sub, ready=False, **params))
    for proc, (params, needle) in zip(procs, cases):
        with proc:
            code = proc.wait(30)
            out, err = proc.output()
        assert code == 2 and needle in err, (params, out, err)
        assert "Traceback" not in out + err
