"""quad_mpc.ros.conversions: the one place for message <-> array conversion."""

import numpy as np
import pytest

from quad_mpc.ros import conversions as cv
from quad_mpc.stamps import MAX_STAMP_NS
from quad_sim.errors import ConfigError

pytestmark = pytest.mark.ros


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
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message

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


def test_path_refilled_in_place_equals_a_new_one():
    rng = np.random.default_rng(2)
    first = cv.path_enu(rng.normal(size=(31, 3)), rng.normal(size=31),
                        [i * 20_000_000 for i in range(31)], 0)
    pos, yaw = rng.normal(size=(31, 3)), rng.normal(size=31)
    stamps = [5_000_000_000 + i * 20_000_000 for i in range(31)]
    again = cv.path_enu(pos, yaw, stamps, 5_000_000_000, out=first)
    assert again is first
    assert again == cv.path_enu(pos, yaw, stamps, 5_000_000_000)
    # another length: a new message
    assert cv.path_enu(pos[:5], yaw[:5], stamps[:5], 0, out=first) is not first
    with pytest.raises(ConfigError):
        cv.path_enu(pos, yaw, [-1] * 31, 0, out=first)
