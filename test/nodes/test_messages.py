"""quad_msgs over real DDS (in process) and their serialization round trips."""

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from quad_mpc.ros import conversions as cv
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory
from quad_mpc.testing import ros_context, spin_until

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
