"""Foundation: quad_msgs over real DDS (in-process), serialization round trips, conversions."""

import numpy as np
import pytest

from quad_mpc.stamps import MAX_STAMP_NS
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from quad_mpc.ros import conversions as cv
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory
from quad_sim.errors import ConfigError
from ros_utils import ros_context, spin_until

pytestmark = pytest.mark.ros


def _filled(msg_type):
    """An instance of msg_type with every field set to a non-default value."""
    m = msg_type()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    m.header.frame_id = "world_ned"
    if msg_type is QuadState:
        m.position.x, m.velocity.y, m.euler.z, m.body_rates.x = 1.0, -2.0, 0.3, 0.04
        m.rotor_speeds = [100.0, 200.0, 300.0, 400.0]
    elif msg_type is Measurement:
        m.indices = bytes([0, 1, 2, 6, 7, 8])
        m.values = [0.1, 0.2, -4.0, 0.01, 0.02, 0.03]
    elif msg_type is ControlInput:
        m.u1, m.u2, m.u3, m.u4 = 6.4, 0.1, -0.2, 0.01
        m.valid_until.sec = 13
    elif msg_type is ReferenceTrajectory:
        m.revision, m.effective_time, m.name, m.spec_yaml = 3, 1.5, "circle", "type: circle\n"
        m.t0, m.dt = 0.0, 0.01
        m.x, m.y, m.z, m.yaw = [0.0, 1.0], [1.0, 0.0], [-4.0, -4.0], [0.0, 0.0]
    elif msg_type is MpcStatus:
        m.mode, m.mode_text, m.solver_status, m.iterations = 2, "fallback_lqr", "solved", 25
        m.solve_time, m.cost, m.fallback, m.disturbance_estimate = 1e-3, 4.5, True, [0.1] * 4
        m.solver_failures_total = 7
    return m


@pytest.mark.parametrize("msg_type", [QuadState, Measurement, ControlInput, ReferenceTrajectory,
                                      MpcStatus])
def test_every_quad_msgs_type_roundtrips(msg_type):
    m = _filled(msg_type)
    data = serialize_message(m)
    back = deserialize_message(data, msg_type)
    assert back == m
    assert back != msg_type()   # the filled message really differs from the default one


def test_state_publish_receive_in_process():
    x = np.arange(12, dtype=float) * 0.1
    received = []
    with ros_context() as ctx:
        pub_node = Node("test_state_pub", context=ctx)
        sub_node = Node("test_state_sub", context=ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pub = pub_node.create_publisher(QuadState, "/quad/state", qos)
        sub_node.create_subscription(QuadState, "/quad/state",
                                     lambda m: received.append(cv.msg_to_state(m)), qos)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(pub_node)
        ex.add_node(sub_node)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(cv.state_to_msg(x, 1_500_000_000))
        assert spin_until(ex, lambda: received, 10.0)
        ex.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    np.testing.assert_array_equal(received[0], x)


def test_measurement_validation():
    good = cv.measurement_to_msg((0, 1, 2), [1.0, 2.0, 3.0], 0)
    idx, vals = cv.msg_to_measurement(good, expected=(0, 1, 2))
    assert idx == (0, 1, 2) and vals.tolist() == [1.0, 2.0, 3.0]
    bad_len = cv.measurement_to_msg((0, 1), [1.0, 2.0, 3.0], 0)
    with pytest.raises(ConfigError, match="2 indices but 3 values"):
        cv.msg_to_measurement(bad_len)
    with pytest.raises(ConfigError, match="non-finite"):
        cv.msg_to_measurement(cv.measurement_to_msg((0,), [float("nan")], 0))
    with pytest.raises(ConfigError, match="distinct and in 0..11"):
        cv.msg_to_measurement(cv.measurement_to_msg((0, 12), [1.0, 2.0], 0))
    with pytest.raises(ConfigError, match="differ from the configured"):
        cv.msg_to_measurement(good, expected=(0, 1, 2, 8))


def test_time_conversion_exact():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012):
        assert cv.time_to_ns(cv.ns_to_time(ns)) == ns
    assert cv.seconds_to_ns(0.25) == 250_000_000


def test_stamps_beyond_int32_seconds_are_refused_not_wrapped():
    """The message setter takes sec = 2^31, serialization would send -2^31: refused."""
    from rclpy.serialization import deserialize_message, serialize_message
    from builtin_interfaces.msg import Time

    top = cv.ns_to_time(MAX_STAMP_NS)
    assert cv.time_to_ns(deserialize_message(serialize_message(top), Time)) == MAX_STAMP_NS
    for ns in (MAX_STAMP_NS + 1, -1, 2 ** 63):
        with pytest.raises(ConfigError, match="not representable"):
            cv.ns_to_time(ns)


def test_odometry_is_enu():
    x = np.zeros(12)
    x[0:3] = [1.0, 2.0, -3.0]
    odom = cv.state_to_odometry(x, 0)
    p = odom.pose.pose.position
    assert (p.x, p.y, p.z) == (2.0, 1.0, 3.0)
    assert odom.header.frame_id == "map" and odom.child_frame_id == "base_link"
