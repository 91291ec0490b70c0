"""replay as a separate process: recorded order and timing, --fast, filters/remaps/clock/start,
QoS from the recorded profiles, and regression mode against a real recorded lockstep run."""

from __future__ import annotations

import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from quad_mpc.ros import conversions as cv
from quad_mpc.bag import BagReader, BagWriter, qos_profile_yaml
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.ros.replay import playback_qos
from quad_mpc.trajectories import SampledTrajectory
from quad_msgs.msg import ControlInput, Measurement, QuadState, ReferenceTrajectory
from quad_mpc.ros.process import NodeProcess
from quad_mpc.testing import RosGraph

pytestmark = pytest.mark.multiprocess

T0 = 1_700_000_000_000_000_000                       # log time of the first message [ns]
GAPS_MS = [0, 40, 10, 90, 20, 60, 30, 120, 50, 10, 80, 40, 70, 20, 100, 30, 60, 40, 50, 80]
OFFSETS_NS = np.cumsum(GAPS_MS) * 10**6              # 20 messages over exactly 1.0 s
# rosbag2 (Humble-era) spelling: integer enums, history "unknown" (3) with depth 0.
ROSBAG2_QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
               "  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n"
               "  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
               "  avoid_ros_namespace_conventions: false\n")


def label(topic: str, msg) -> str:
    if topic == "/quad/reference":
        return "ref"
    if isinstance(msg, QuadState):
        return f"state{cv.time_to_ns(msg.header.stamp)}"
    return msg.data


def expected_labels() -> list[str]:
    return ["ref"] + [f"state{i}" if i % 2 else f"m{i}" for i in range(1, len(OFFSETS_NS))]


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    """20 messages on three topics with irregular gaps: a latched reference, states, strings."""
    path = tmp_path_factory.mktemp("replay") / "bag"
    traj = SampledTrajectory(0.0, 0.1, np.zeros((5, 3)), np.zeros(5))
    with BagWriter(path) as writer:
        writer.add_topic("/quad/reference", "quad_msgs/msg/ReferenceTrajectory",
                         qos_profile_yaml(durability="transient_local", depth=1))
        writer.add_topic("/quad/state", "quad_msgs/msg/QuadState", qos_profile_yaml(depth=50))
        writer.add_topic("/test/chatter", "std_msgs/msg/String", ROSBAG2_QOS)
        for i, offset in enumerate(OFFSETS_NS):
            log = T0 + int(offset)
            if i == 0:
                writer.write("/quad/reference", serialize_message(cv.reference_to_msg(traj, 0)),
                             log)
            elif i % 2:
                writer.write("/quad/state", serialize_message(
                    cv.state_to_msg(np.zeros(12), i)), log)
            else:
                writer.write("/test/chatter", serialize_message(String(data=f"m{i}")), log)
    return path


class Receiver:
    """In-process subscriptions on the bag's topics, recording (label, arrival time)."""

    def __init__(self, ctx, chatter: str = "/test/chatter") -> None:
        self.node = Node("test_replay_receiver", context=ctx)
        self.got: list[tuple[str, float]] = []
        self.clock: list[int] = []
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        for topic, cls, qos in (("/quad/reference", ReferenceTrajectory, LATCHED),
                                ("/quad/state", QuadState, DATA), (chatter, String, reliable)):
            self.node.create_subscription(
                cls, topic, lambda m, t=topic: self.got.append((label(t, m), time.monotonic())),
                qos)
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.clock.append(cv.time_to_ns(m.clock)), reliable)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)

    def close(self) -> None:
        # Explicitly: a leaked subscriber on /quad/state would satisfy the next test's waits.
        self.executor.shutdown()
        self.node.destroy_node()

    def spin_while(self, proc: NodeProcess, timeout: float = 30.0) -> int:
        """Spin while ``proc`` runs (it exits once every message was acknowledged)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.popen.poll() is None:
            self.executor.spin_once(timeout_sec=0.005)
        end = time.monotonic() + 0.3           # take what was acknowledged but not yet taken
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
        return proc.wait(10)


def replay(graph: RosGraph, args, chatter: str = "/test/chatter"):
    """Run replay on ``graph`` with a Receiver; returns (code, out, err, receiver)."""
    graph.node                          # the graph's context, for the receiver
    rx = Receiver(graph.context, chatter)
    try:
        proc = graph.start("replay", args=[str(a) for a in args], ready=False)
        code = rx.spin_while(proc)
        out, err = proc.output()
    finally:
        rx.close()
    return code, out, err, rx


# ------------------------------------------------------------------------ playback
def test_rate_1_reproduces_order_and_timing(bag, ros_graph):
    code, out, err, rx = replay(ros_graph, [bag, "--wait-for-subscribers", 15])
    assert code == 0, err
    assert "Traceback" not in out + err and "no subscriber" not in err
    # the latched reference reached a TRANSIENT_LOCAL subscription: published transient local
    assert [name for name, _ in rx.got] == expected_labels()
    arrival = np.array([t for _, t in rx.got])
    arrival -= arrival[0]
    assert abs(arrival[-1] - 1.0) <= 0.2, arrival
    np.testing.assert_allclose(np.diff(arrival), np.diff(OFFSETS_NS) * 1e-9, atol=0.05)
    print(f"rate 1: total {arrival[-1]:.4f} s (recorded 1.0 s), worst gap error "
          f"{np.max(np.abs(np.diff(arrival) - np.diff(OFFSETS_NS) * 1e-9)) * 1e3:.2f} ms")


def test_fast_is_faster_and_keeps_the_order_per_topic(bag, ros_graph):
    code, out, err, rx = replay(ros_graph, [bag, "--fast", "--wait-for-subscribers", 15])
    assert code == 0, err
    names = [name for name, _ in rx.got]
    for prefix in ("state", "m", "ref"):
        assert ([n for n in names if n.startswith(prefix)]
                == [n for n in expected_labels() if n.startswith(prefix)])
    span = rx.got[-1][1] - rx.got[0][1]
    assert span < 0.5, span
    assert "published 20 messages" in out


def test_topics_remap_clock_and_start(bag, ros_graph):
    code, out, err, rx = replay(ros_graph, [bag, "--fast", "--topics", "/test/chatter", "--remap",
                                 "/test/chatter:=/test/echo", "--clock", "--start", 0.5,
                                 "--wait-for-subscribers", 15], chatter="/test/echo")
    assert code == 0, err
    kept = [i for i, off in enumerate(OFFSETS_NS) if off >= 5 * 10**8 and i and i % 2 == 0]
    assert [name for name, _ in rx.got] == [f"m{i}" for i in kept]
    # --fast: one /clock message (the log time) before every message
    assert rx.clock == [T0 + int(OFFSETS_NS[i]) for i in kept]


def test_playback_qos_follows_the_recorded_profiles():
    latched = playback_qos(qos_profile_yaml(durability="transient_local", depth=1))
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    rosbag2 = playback_qos(ROSBAG2_QOS)
    assert rosbag2.reliability == ReliabilityPolicy.RELIABLE and rosbag2.depth == 10
    assert rosbag2.durability == DurabilityPolicy.VOLATILE
    mixed = yaml.safe_load(qos_profile_yaml(durability="transient_local")) + yaml.safe_load(
        qos_profile_yaml(reliability="best_effort", depth=7))
    qos = playback_qos(yaml.safe_dump(mixed))
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.durability == DurabilityPolicy.VOLATILE and qos.depth == 10
    assert playback_qos("").reliability == ReliabilityPolicy.RELIABLE


def test_ctrl_c_exits_130_without_traceback(bag, ros_graph):
    proc = ros_graph.start("replay", args=[str(bag), "--rate", "0.05"], ready=False)
    time.sleep(1.5)
    t0 = time.monotonic()
    code = proc.stop(signal.SIGINT)
    elapsed = time.monotonic() - t0
    out, err = proc.output()
    assert code == 130 and elapsed < 2.5, (code, err)
    assert "Traceback" not in out + err


# ------------------------------------------------------------------------ regression
# Not the defaults (N = M = 30); the largest OSQP time limit (< Ts = 0.02 s) so that no solve
# stops on the wall clock even on a loaded machine (that would make the run irreproducible).
MPC_PARAMS = {"wait_for_reference": True, "mpc.N": 15, "mpc.M": 15, "mpc.time_limit": 0.019}


def params_file(directory: Path, name: str, params: dict) -> str:
    path = directory / f"{name}.params.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return str(path)


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory) -> Path:
    """A real lockstep run (recorder, mpc_node, sim_node) with a latched reference."""
    d = tmp_path_factory.mktemp("regression")
    t = np.arange(31) * 0.1
    traj = SampledTrajectory(0.0, 0.1, np.column_stack([0.2 * t, 0.1 * t, -0.5 * t]),
                             0.05 * t)
    rec_params = {"output_dir": str(d / "bag"),
                  "run_config": json.dumps({"mpc_node": MPC_PARAMS, "seed": 0})}
    with RosGraph(d / "logs", node_name="test_reference_pub") as graph:
        pub = graph.node.create_publisher(ReferenceTrajectory, "/quad/reference", LATCHED)
        pub.publish(cv.reference_to_msg(traj, 0, name="regression_test"))
        rec = graph.start("recorder_node", args=["--ros-args", "--params-file",
                                                 params_file(d, "rec", rec_params)])
        mpc = graph.start("mpc_node", args=["--ros-args", "--params-file",
                                            params_file(d, "mpc", MPC_PARAMS)])
        graph.wait_for_subscribers({"/quad/measurement": {"mpc_node", "recorder_node"},
                                    "/quad/reference": {"mpc_node", "recorder_node"},
                                    "/quad/control": {"recorder_node"}})
        sim = graph.start("sim_node", args=["--ros-args", "-p", "duration:=2.0", "-p",
                                            "min_state_subscribers:=1", "-p",
                                            "start_delay:=1.0"])
        assert sim.wait(60) == 0, sim.output()
        assert mpc.stop(signal.SIGINT) == 0
        assert rec.stop(signal.SIGINT) == 0, rec.output()
    return d / "bag"


def rewrite(src: Path, dst: Path, modify=None, keep_metadata: bool = True) -> Path:
    """Copy a bag message by message with BagWriter; ``modify(message)`` returns the
    (topic, data, log_time_ns) records to write instead of the message."""
    reader = BagReader(src)
    meta, definitions = reader.channel_metadata, reader.definitions
    with BagWriter(dst) as writer:
        if keep_metadata:
            for name, data in reader.metadata.items():
                if name != "rosbag2":
                    writer.add_metadata(name, data)
        for topic, type_name in reader.topics.items():
            writer.add_topic(topic, type_name, meta[topic]["offered_qos_profiles"],
                             definition=definitions[type_name][1])
        for message in reader.messages():
            records = (modify(message) if modify else
                       [(message.topic, message.data, message.log_time_ns)])
            for topic, data, log_time in records:
                writer.write(topic, data, log_time)
    return dst


def regression(graph: RosGraph, bag: Path, *extra) -> tuple[int, str, str]:
    proc = graph.start("replay", args=[str(bag), "--regression", *map(str, extra)],
                       ready=False)
    code = proc.wait(60)
    out, err = proc.output()
    assert "Traceback" not in out + err
    return code, out, err


def test_regression_reproduces_the_recorded_controls_bit_identically(run_bag, ros_graph):
    reader = BagReader(run_bag)
    assert reader.counts["/quad/reference"] == 1 and reader.counts["/quad/measurement"] == 100
    code, out, err = regression(ros_graph, run_bag)
    assert code == 0, out + err
    assert "100 steps compared" in out and "bit-identical" in out
    assert "u1 0.000e+00, u2 0.000e+00, u3 0.000e+00, u4 0.000e+00" in out


def tamper(message):
    """Control of t = 0.8 s: u2 + 1e-9 N."""
    if message.topic == "/quad/control":
        msg = deserialize_message(message.data, ControlInput)
        if cv.time_to_ns(msg.header.stamp) == 40 * 20_000_000:
            msg.u2 += 1e-9
            return [(message.topic, serialize_message(msg), message.log_time_ns)]
    return [(message.topic, message.data, message.log_time_ns)]


def test_regression_detects_a_tampered_control(run_bag, tmp_path, ros_graph):
    bag = rewrite(run_bag, tmp_path / "tampered", tamper)
    code, out, err = regression(ros_graph, bag)
    assert code == 1, out + err
    assert "DIFFERENT: 1 steps exceed the tolerance 0, first at t=0.800000 s" in out


def test_regression_tolerance_and_inputs_the_controller_never_saw(run_bag, tmp_path, ros_graph):
    """A measurement without recorded control or status (the recorded controller never got
    it, e.g. a start-up race) is not fed: feeding this one, 5 m off, would change every
    later control. The tampered step passes a 1e-6 tolerance."""
    def inject(message):
        records = tamper(message)
        msg = deserialize_message(message.data, Measurement) \
            if message.topic == "/quad/measurement" else None
        if msg is not None and cv.time_to_ns(msg.header.stamp) == 20 * 20_000_000:
            bogus = cv.measurement_to_msg(msg.indices, np.asarray(msg.values) + 5.0,
                                          20 * 20_000_000 - 1000)
            records.insert(0, (message.topic, serialize_message(bogus),
                               message.log_time_ns - 1))
        return records

    bag = rewrite(run_bag, tmp_path / "injected", inject)
    assert BagReader(bag).counts["/quad/measurement"] == 101
    code, out, err = regression(ros_graph, bag, "--tolerance", "1e-6")
    assert code == 0, out + err
    assert "100 steps compared" in out and "1 recorded /quad/measurement message(s) not fed" in out


def test_regression_uses_the_recorded_parameters(run_bag, tmp_path, ros_graph):
    """Without run_config the fresh mpc_node runs its defaults (N = 30) and differs."""
    bag = rewrite(run_bag, tmp_path / "no_config", keep_metadata=False)
    code, out, err = regression(ros_graph, bag)
    assert code == 1, out + err
    assert "no run_config metadata" in err


def test_bad_input_exits_2_with_one_line(bag, tmp_path, ros_graph):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    for args, needle in (([str(bag), "--regression", "--tolerance", "-1"], "--tolerance"),
                         ([str(garbage)], "not an MCAP file"),
                         ([str(tmp_path / "missing")], "does not exist"),
                         ([str(bag), "--regression"], "no /quad/measurement"),
                         ([str(bag), "--topics", "/nope"], "not in the bag")):
        proc = ros_graph.start("replay", args=args, ready=False)
        code = proc.wait(30)
        out, err = proc.output()
        lines = [line for line in err.splitlines()
                 if line.startswith("replay:") and not line.startswith("replay: warning")]
        assert code == 2 and len(lines) == 1 and needle in lines[0], (args, out, err)
        assert "Traceback" not in out + err


def test_a_truncated_bag_is_refused_unless_the_readable_part_is_asked_for(bag, tmp_path,
                                                                          ros_graph):
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    (mcap,) = cut.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 2 // 3])
    proc = ros_graph.start("replay", args=[str(cut), "--fast"], ready=False)
    code = proc.wait(30)
    out, err = proc.output()
    assert code == 2 and "damaged or truncated" in err and "readable: " in err, (out, err)
    assert "--readable-part" in err and "Traceback" not in out + err
    proc = ros_graph.start("replay", args=[str(cut), "--fast", "--readable-part"], ready=False)
    code = proc.wait(30)
    out, err = proc.output()
    assert code == 0 and "using the readable part" in err, (out, err)
