"""reference_node as its own process over real DDS: latched delivery to late joiners, exact
samples, run-time switches through the parameter service (atomic, immediate, refused), the
ENU mirrors, and a clean SIGINT stop."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from quad_msgs.msg import ReferenceTrajectory
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock

from quad_mpc.ros import conversions as cv
from quad_mpc import frames
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import NAMESPACE, TOPICS
from quad_mpc.trajectories import make_trajectory
from quad_mpc.testing import RosGraph, spin_until, wait_for_output

pytestmark = pytest.mark.multiprocess

DT, DURATION = 0.01, 20.0
CIRCLE = {"type": "circle", "radius": 2.0, "omega": 0.2}
WALL_NAME = f"t_ref_wall_{os.getpid()}"
SIM_NAME = f"t_ref_sim_{os.getpid()}"


# ------------------------------------------------------------------------ helpers
class Client:
    """The test's side of the graph: its node and executor, parameter clients, subscribers."""

    def __init__(self, graph: RosGraph) -> None:
        self.node = graph.node
        self.ex = graph.executor

    def spin_until(self, predicate, timeout: float = 10.0) -> bool:
        return spin_until(self.ex, predicate, timeout)

    def latched_reference(self, topic: str = TOPICS["reference"],
                          timeout: float = 10.0) -> ReferenceTrajectory:
        """A fresh (late-joining) subscriber's view of the reference topic."""
        got: list = []
        sub = self.node.create_subscription(ReferenceTrajectory, topic, got.append, LATCHED)
        try:
            assert self.spin_until(lambda: got, timeout), "no latched reference received"
            return got[-1]
        finally:
            self.node.destroy_subscription(sub)

    def params(self, remote: str) -> AsyncParameterClient:
        # The nodes run in the vehicle namespace (/quad by default), the client at the root.
        client = AsyncParameterClient(self.node, f"{NAMESPACE}/{remote}")
        assert client.wait_for_services(timeout_sec=10.0), f"{remote}: no parameter services"
        return client

    def call(self, future, timeout: float = 10.0):
        assert self.spin_until(future.done, timeout), "parameter service did not answer"
        return future.result()

    def set_atomically(self, client: AsyncParameterClient, **values):
        params = [Parameter(k.replace("__", "."), value=v) for k, v in values.items()]
        return self.call(client.set_parameters_atomically(params)).result



def _subscribe(client: Client, msg_type, topic: str, qos=LATCHED) -> list:
    received: list = []
    client.node.create_subscription(msg_type, topic, received.append, qos)
    return received


def _arrays(msg: ReferenceTrajectory):
    """(SampledTrajectory, start_time_ns) of a received reference."""
    return cv.msg_to_reference(msg)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The module's processes and the test's node (``t_ref_client_<pid>``)."""
    with RosGraph(tmp_path_factory.mktemp("reference_node"),
                  node_name=f"t_ref_client_{os.getpid()}") as g:
        yield g


@pytest.fixture(scope="module")
def client(graph):
    return Client(graph)


@pytest.fixture(scope="module")
def wall_node(graph):
    # Wall time: sim time is the default.
    args = ["--ros-args", "-r", f"__node:={WALL_NAME}", "-p", "use_sim_time:=false",
            "-p", "trajectory.type:=circle",
            "-p", "trajectory.params_yaml:='{radius: 2.0, omega: 0.2}'",
            "-p", f"sample_dt:={DT}", "-p", f"duration:={DURATION}",
            "-p", "setpoint_rate:=20.0"]
    proc = graph.start("reference_node", args=args, node=WALL_NAME, label="wall")
    assert wait_for_output(proc, "reference revision 0", 20.0), proc.output()[1]
    return proc


#: The sim-time node's topics are remapped, so it never mixes with the wall-clock node.
SIM_TOPICS = {k: f"/t_sim{TOPICS[k]}" for k in ("reference", "reference_path", "setpoint")}


@pytest.fixture(scope="module")
def sim_node(graph):
    args = ["--ros-args", "-r", f"__node:={SIM_NAME}", "-p", "use_sim_time:=true",
            "-p", "setpoint_rate:=50.0"]
    for key, topic in SIM_TOPICS.items():
        args += ["-r", f"{TOPICS[key]}:={topic}"]
    # its topics are remapped: not ready by the package node's publishers, by its log line
    proc = graph.start("reference_node", args=args, label="sim", ready=False)
    assert wait_for_output(proc, "reference revision 0", 20.0), proc.output()[1]
    return proc


# ------------------------------------------------------------------------ wall-clock node
def test_late_joiner_gets_exact_samples(wall_node, client):
    msg = client.latched_reference()      # subscribed only after the node published
    traj, start_ns = _arrays(msg)
    expected = make_trajectory(CIRCLE).discretize(DT, DURATION)
    assert msg.revision == 0 and msg.name == "circle" and msg.effective_time == 0.0
    assert (traj.t0, traj.dt, len(traj)) == (expected.t0, expected.dt, len(expected)) \
        == (0.0, DT, 2001)
    np.testing.assert_array_equal(traj.positions, expected.positions)
    np.testing.assert_array_equal(traj.yaws, expected.yaws)
    np.testing.assert_array_equal(traj.velocities, expected.velocities)
    assert make_trajectory(yaml.safe_load(msg.spec_yaml)).to_spec() \
        == make_trajectory(CIRCLE).to_spec()
    # start_time 0 without sim time = the node's start (not the 1970 epoch)
    assert abs(start_ns - time.time_ns()) < 120e9


def test_invalid_switch_is_refused_and_changes_nothing(wall_node, client):
    params = client.params(WALL_NAME)
    before = client.latched_reference()
    watch = _subscribe(client, ReferenceTrajectory, TOPICS["reference"])
    assert client.spin_until(lambda: watch)          # the current revision, latched
    bad = [({"trajectory__type": "no_such_type"}, "unknown trajectory type"),
           ({"trajectory__params_yaml": "{radius: -1.0}"}, "radius must be >= 0"),
           ({"trajectory__params_yaml": "{radius: 2.0, wingspan: 3}"}, "unknown key"),
           ({"trajectory__params_yaml": "{radius: [1, 2]}"}, "radius"),
           ({"trajectory__params_yaml": "radius: 1: 2"}, "not valid YAML"),
           ({"trajectory__type": "helix", "trajectory__params_yaml": "[1, 2]"}, "mapping"),
           ({"trajectory__type": "circle", "switch_time": -0.5}, "switch_time")]
    for values, reason in bad:
        result = client.set_atomically(params, **values)
        assert not result.successful, values
        assert reason in result.reason, (values, result.reason)
    ro = client.call(params.set_parameters([Parameter("sample_dt", value=0.02)])).results[0]
    assert not ro.successful and "read-only" in ro.reason
    client.spin_until(lambda: len(watch) > 1, 0.5)
    assert len(watch) == 1, "a refused change published a revision"
    after = client.latched_reference()
    assert after.revision == before.revision
    assert after.x == before.x and after.name == before.name
    got = client.call(params.get_parameters(["trajectory.type", "trajectory.params_yaml"]))
    assert [v.string_value for v in got.values][0] == before.name


def test_switch_at_given_time_arrives_as_next_revision(wall_node, client):
    params = client.params(WALL_NAME)
    old_msg = client.latched_reference()
    old, start_old = _arrays(old_msg)
    watch = _subscribe(client, ReferenceTrajectory, TOPICS["reference"])
    helix = {"type": "helix", "radius": 1.5, "climb_rate": 0.2}
    result = client.set_atomically(params, trajectory__type="helix",
                                   trajectory__params_yaml="{radius: 1.5, climb_rate: 0.2}",
                                   switch_time=5.0)
    assert result.successful, result.reason
    assert client.spin_until(lambda: watch and watch[-1].revision == old_msg.revision + 1)
    msg = watch[-1]
    new, start_ns = _arrays(msg)
    assert (msg.name, msg.effective_time, start_ns) == ("helix", 5.0, start_old)
    assert (new.t0, new.dt) == (old.t0, old.dt)
    times = msg.t0 + np.arange(len(msg.x)) * msg.dt
    k = int(np.count_nonzero(times < 5.0))
    assert k == 500 and len(times) == 2501          # 5 s of circle, then 20 s of helix
    np.testing.assert_array_equal(new.positions[:k], old.positions[:k])
    np.testing.assert_array_equal(new.velocities[:k], old.velocities[:k])
    s = make_trajectory(helix).sample_many(times[k:] - 5.0)
    np.testing.assert_array_equal(new.positions[k:], s.position)
    np.testing.assert_array_equal(new.velocities[k:], s.velocity)
    np.testing.assert_array_equal(new.yaws[k:], s.yaw)
    assert make_trajectory(yaml.safe_load(msg.spec_yaml)).to_spec() \
        == make_trajectory(helix).to_spec()
    late = client.latched_reference()                # late joiners get the new revision
    assert late.revision == msg.revision and late.x == msg.x


def test_single_parameter_immediate_switch(wall_node, client):
    """Plain SetParameters (one parameter at a time) with switch_time -1: now."""
    params = client.params(WALL_NAME)
    res = client.call(params.set_parameters([Parameter("switch_time", value=-1.0)]))
    assert res.results[0].successful            # no trajectory change: no revision
    before = client.latched_reference()
    watch = _subscribe(client, ReferenceTrajectory, TOPICS["reference"])
    t_call = time.time_ns()
    res = client.call(params.set_parameters(
        [Parameter("trajectory.params_yaml", value="{radius: 0.5}")]))
    t_done = time.time_ns()
    assert res.results[0].successful, res.results[0].reason
    assert client.spin_until(lambda: watch and watch[-1].revision == before.revision + 1)
    msg = watch[-1]
    start_ns = cv.time_to_ns(msg.start_time)
    assert (t_call - start_ns) * 1e-9 <= msg.effective_time <= (t_done - start_ns) * 1e-9
    traj, _ = _arrays(msg)
    k = int(np.count_nonzero(traj.times < msg.effective_time))
    old, _ = _arrays(before)
    np.testing.assert_array_equal(traj.positions[:k], old.positions[:k])
    ref = make_trajectory({"type": before.name, "radius": 0.5})   # still the helix type
    s = ref.sample_many(traj.times[k:] - msg.effective_time)
    np.testing.assert_array_equal(traj.positions[k:], s.position)


def test_stops_cleanly_on_sigint(wall_node):
    t0 = time.monotonic()
    code = wall_node.stop(signal.SIGINT, timeout=10)
    elapsed = time.monotonic() - t0
    out, err = wall_node.output()
    assert code == 0, err
    assert elapsed < 2.5, f"took {elapsed:.2f} s to stop"
    assert "Traceback" not in out + err


# ------------------------------------------------------------------------ sim-time node
def test_sim_time_setpoint_path_and_immediate_switch(sim_node, client):
    """use_sim_time: setpoints follow /clock, the path is decimated ENU, and an immediate
    switch takes effect exactly at the /clock time."""
    c = client
    msg = c.latched_reference(SIM_TOPICS["reference"])
    ref, start_ns = _arrays(msg)
    assert start_ns == 0                                  # sim time 0
    assert len(ref) == 12001                              # default_duration 120 s at 0.01 s
    paper = make_trajectory({"type": "circle"}).discretize(0.01, 120.0)
    np.testing.assert_array_equal(ref.positions, paper.positions)

    paths = _subscribe(c, Path, SIM_TOPICS["reference_path"])
    assert c.spin_until(lambda: paths)
    path = paths[-1]
    assert path.header.frame_id == "map" and 1000 < len(path.poses) <= 2000
    first, last = path.poses[0], path.poses[-1]
    np.testing.assert_allclose([first.pose.position.x, first.pose.position.y,
                                first.pose.position.z], frames.ned_to_enu(ref.positions[0]))
    assert cv.time_to_ns(last.header.stamp) == cv.seconds_to_ns(120.0)
    np.testing.assert_allclose([last.pose.position.x, last.pose.position.y,
                                last.pose.position.z], frames.ned_to_enu(ref.positions[-1]))

    # drive /clock from 10 s in 10 ms steps; setpoints are the reference at their stamps
    setpoints = _subscribe(c, PoseStamped, SIM_TOPICS["setpoint"], 50)
    clock_pub = c.node.create_publisher(Clock, TOPICS["clock"], DATA)
    now = {"ns": 10_000_000_000}

    def tick():
        now["ns"] += 10_000_000
        clock_pub.publish(Clock(clock=cv.ns_to_time(now["ns"])))

    timer = c.node.create_timer(0.005, tick)
    assert c.spin_until(lambda: len(setpoints) >= 5, 15.0), "no setpoints on sim time"
    timer.cancel()
    stamps = [cv.time_to_ns(sp.header.stamp) for sp in setpoints]
    # on the 50 Hz (setpoint_rate) grid of the node clock, none skipped (late timers catch up)
    assert all(t % 20_000_000 == 0 for t in stamps), stamps
    assert np.all(np.diff(stamps) == 20_000_000), stamps
    for sp in setpoints:
        t_ns = cv.time_to_ns(sp.header.stamp)
        assert 10_000_000_000 <= t_ns <= now["ns"]
        s = ref.sample(t_ns * 1e-9)
        expected = cv.pose_stamped_enu(s.position, s.yaw, t_ns)
        assert sp.header.frame_id == "map"
        np.testing.assert_allclose(
            [sp.pose.position.x, sp.pose.position.y, sp.pose.position.z],
            [expected.pose.position.x, expected.pose.position.y, expected.pose.position.z],
            rtol=0, atol=1e-12)

    # hold the clock at 12.34 s, then switch with switch_time -1 (the default)
    hold = 12_340_000_000
    for _ in range(20):
        clock_pub.publish(Clock(clock=cv.ns_to_time(hold)))
        c.spin_until(lambda: False, 0.01)
    watch = _subscribe(c, ReferenceTrajectory, SIM_TOPICS["reference"])
    assert c.spin_until(lambda: watch)
    params = c.params(SIM_NAME)
    result = c.set_atomically(params, trajectory__type="figure_eight")
    assert result.successful, result.reason
    assert c.spin_until(lambda: watch[-1].revision == 1)
    msg = watch[-1]
    assert msg.effective_time == hold * 1e-9 and msg.name == "figure_eight"
    new, _ = _arrays(msg)
    k = int(np.count_nonzero(new.times < msg.effective_time))
    np.testing.assert_array_equal(new.positions[:k], ref.positions[:k])
    s = make_trajectory({"type": "figure_eight"}).sample_many(new.times[k:] - hold * 1e-9)
    np.testing.assert_array_equal(new.positions[k:], s.position)
