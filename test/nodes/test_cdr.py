"""quad_mpc.cdr: the struct-packed CDR bytes are the messages the object conversions build,
and the readers take what rclpy serialized."""

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from quad_mpc import cdr
from quad_mpc.ros import conversions as cv
from quad_mpc.stamps import MAX_STAMP_NS
from quad_sim.errors import ConfigError

pytestmark = pytest.mark.ros

RNG = np.random.default_rng(7)
STAMPS = (0, 1, 999_999_999, 123_456_789_012, MAX_STAMP_NS)


def _same(data: bytes, msg) -> None:
    """``data`` deserializes to ``msg`` and is as long as rclpy's bytes of it."""
    assert deserialize_message(data, type(msg)) == msg
    assert len(data) == len(serialize_message(msg))


@pytest.mark.parametrize("stamp", STAMPS)
def test_state_odometry_clock(stamp):
    x, w = RNG.normal(size=12) * 10, RNG.uniform(0, 900, size=4)
    _same(cv.state_to_cdr(x, stamp, w, 2**64 - 1), cv.state_to_msg(x, stamp, w, 2**64 - 1))
    _same(cv.state_to_cdr(x, stamp), cv.state_to_msg(x, stamp))
    _same(cv.odometry_to_cdr(x, stamp), cv.state_to_odometry(x, stamp))
    _same(cv.clock_to_cdr(stamp), Clock(clock=cv.ns_to_time(stamp)))
    assert cv.clock_from_cdr(serialize_message(Clock(clock=cv.ns_to_time(stamp)))) == stamp


@pytest.mark.parametrize("stamp", STAMPS)
def test_tf_message(stamp):
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    from quad_mpc import frames

    x = RNG.normal(size=12) * 10
    data = cv.body_transform_to_cdr(x, stamp, "uav2/odom", "uav2/base_link")
    t = TransformStamped()
    t.header.stamp = cv.ns_to_time(stamp)
    t.header.frame_id, t.child_frame_id = "uav2/odom", "uav2/base_link"
    translation, rotation = frames.body_pose_enu(x)
    tr, ro = t.transform.translation, t.transform.rotation
    tr.x, tr.y, tr.z = translation.tolist()
    ro.x, ro.y, ro.z, ro.w = rotation.tolist()
    _same(data, TFMessage(transforms=[t]))


def test_clock_bytes_rejected():
    with pytest.raises(ConfigError, match="malformed Clock"):
        cv.clock_from_cdr(cv.clock_to_cdr(5)[:8])


@pytest.mark.parametrize("n", [0, 1, 31])
def test_path_and_pose(n):
    pos, yaw = RNG.normal(size=(n, 3)), RNG.normal(size=n)
    stamps = [20_000_000 * (i + 1) for i in range(n)]
    _same(cv.path_enu_cdr(pos, yaw, stamps, 7), cv.path_enu(pos, yaw, stamps, 7))
    _same(cv.path_enu_cdr(pos, None, stamps, 7), cv.path_enu(pos, None, stamps, 7))
    p, y = RNG.normal(size=3), float(RNG.normal())
    _same(cv.pose_stamped_enu_cdr(p, y, 5), cv.pose_stamped_enu(p, y, 5))
    with pytest.raises(ConfigError, match="not representable"):
        cv.path_enu_cdr(np.zeros((1, 3)), None, [-1], 0)


@pytest.mark.parametrize("k", [0, 1, 3, 8, 12])
def test_measurement_both_ways(k):
    idx, y = tuple(range(12 - k, 12)), RNG.normal(size=k)
    data = cv.measurement_to_cdr(bytes(idx), y, 5_000_000, 42, 2 ** 64 - 1)
    msg = cv.measurement_to_msg(idx, y, 5_000_000, 42, 2 ** 64 - 1)
    _same(data, msg)
    for raw in (data, serialize_message(msg)):
        m = cv.measurement_from_cdr(raw)
        assert (m.stamp_ns, m.stamp.sec, m.stamp.nanosec, m.run_token, m.sequence) == (
            5_000_000, 0, 5_000_000, 42, 2 ** 64 - 1)
        if k:
            got_idx, got_y = cv.measurement_values(m, expected=idx)
            assert got_idx == idx and got_y.tolist() == y.tolist()


def test_measurement_values_validated_as_messages_are():
    m = cv.measurement_from_cdr(serialize_message(cv.measurement_to_msg((0, 1), [1.0, 2.0,
                                                                               3.0], 0)))
    with pytest.raises(ConfigError, match="2 indices but 3 values"):
        cv.measurement_values(m)
    nan = cv.measurement_from_cdr(cv.measurement_to_cdr(b"\x00", [float("nan")], 0))
    with pytest.raises(ConfigError, match="non-finite"):
        cv.measurement_values(nan)
    with pytest.raises(ConfigError, match="differ from the configured"):
        cv.measurement_values(nan, expected=(3,))


@pytest.mark.parametrize("frame_id", ["base_frd", "safe_stop", "", "x" * 37])
def test_control_both_ways(frame_id):
    u = RNG.normal(size=4)
    msg = cv.control_to_msg(u, 20_000_000, 40_000_000, 2**63 + 3, 17)
    msg.header.frame_id = frame_id
    _same(cv.control_to_cdr(u, 20_000_000, 40_000_000, 2**63 + 3, 17, frame_id), msg)
    c = cv.control_from_cdr(serialize_message(msg))
    assert (c.stamp_ns, c.frame_id, c.run_token, c.sequence, c.valid_until_ns) == (
        20_000_000, frame_id, 2**63 + 3, 17, 40_000_000)
    assert cv.control_values(c).tolist() == u.tolist()
    assert (c.stamp.sec, c.stamp.nanosec) == (0, 20_000_000)


def test_control_values_and_bytes_rejected():
    bad = cv.control_from_cdr(cv.control_to_cdr([1.0, float("inf"), 0.0, 0.0], 0, 1))
    with pytest.raises(ConfigError, match="non-finite"):
        cv.control_values(bad)
    good = cv.control_to_cdr([1.0, 2.0, 3.0, 4.0], 0, 1)
    for broken in (good[:30], good[:4], b"\x00\x01\x00\x00" + b"\xff" * 12):
        with pytest.raises(ConfigError, match="malformed ControlInput"):
            cv.control_from_cdr(broken)
    with pytest.raises(ConfigError, match="malformed Measurement"):
        cv.measurement_from_cdr(cv.measurement_to_cdr(bytes(range(6)), [0.0] * 6, 0)[:50])
    with pytest.raises(ConfigError, match="not representable"):
        cv.control_to_cdr([0.0] * 4, MAX_STAMP_NS + 1, 0)


def test_other_encodings_fall_back_to_rclpy():
    """Bytes that are not little-endian plain CDR are read by rclpy (or refused)."""
    with pytest.raises(ConfigError, match="malformed ControlInput"):
        cv.control_from_cdr(b"\x00\x00\x00\x00" + b"\x01" * 8)


@pytest.mark.parametrize("dist", [[], [0.5, -0.25, 3.0], [1.0] * 6])
def test_status(dist):
    fields = dict(mode=2, mode_text="fallback lqr", solver_status="", iterations=7,
                  solve_time=1e-3, step_time=2e-3, cost=3.5, fallback=True, clipped=False,
                  disturbance_estimate=dist, disturbance_model="input", predicted_length=31,
                  solver_failures_total=3, messages_lost_total=9, rejected_foreign=2)
    _same(cv.status_to_cdr(42, **fields), cv.status_to_msg(42, **fields))
    _same(cv.status_to_cdr(42), cv.status_to_msg(42))
    with pytest.raises(ConfigError, match="no field"):
        cv.status_to_cdr(0, no_such_field=1)


def test_every_status_field_is_encoded():
    """cdr.STATUS_FIELDS lists MpcStatus's fields in message order (a new field fails here)."""
    names = [n for n in MpcStatus.get_fields_and_field_types() if n != "header"]
    assert [n for n, _ in cdr.STATUS_FIELDS] == names



def test_layouts_follow_the_message_definitions():
    """The packed layouts assume these fields in this order (a changed .msg fails here)."""
    assert list(QuadState.get_fields_and_field_types()) == [
        "header", "run_token", "position", "velocity", "euler", "body_rates", "rotor_speeds"]
    assert list(Measurement.get_fields_and_field_types()) == [
        "header", "run_token", "sequence", "indices", "values"]
    assert list(ControlInput.get_fields_and_field_types()) == [
        "header", "run_token", "sequence", "u1", "u2", "u3", "u4", "valid_until"]
    assert list(Odometry.get_fields_and_field_types()) == [
        "header", "child_frame_id", "pose", "twist"]


def test_diagnostics_message():
    from diagnostic_msgs.msg import DiagnosticStatus

    from quad_mpc import diagnostics as dg

    up = dg.Updater("mpc_node", hardware_id="quad")
    up.add("controller", lambda s: (s.add("fallbacks", 2), s.summary(dg.WARN, "fallbacks")))
    msg = cv.diagnostics_to_msg(up.update(), 1_500_000_000)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
    (status,) = msg.status
    assert status.level == DiagnosticStatus.WARN and status.name == "mpc_node: controller"
    assert status.hardware_id == "quad" and status.message == "fallbacks"
    assert [(kv.key, kv.value) for kv in status.values] == [("fallbacks", "2")]
    assert [bytes([lv]) for lv in dg.Level] == [DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                                DiagnosticStatus.ERROR, DiagnosticStatus.STALE]


def test_markers_message():
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    from quad_mpc import markers

    for n in (0, 1, 11):
        specs = [*markers.body_markers("quad/base_link", 0.23),
                 markers.path_marker_ned(markers.NS_PREDICTED, RNG.normal(size=(n, 3)))]
        expected = MarkerArray()
        for s in specs:
            m = Marker(ns=s.ns, id=s.id, type=cv.MARKER_TYPES[s.kind], action=Marker.ADD,
                       frame_locked=s.frame_locked)
            m.header.stamp = cv.ns_to_time(2_000_000_000)
            m.header.frame_id = s.frame_id
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = s.scale
            m.color.r, m.color.g, m.color.b, m.color.a = s.color
            m.points = [Point(x=x, y=y, z=z) for x, y, z in s.points.tolist()]
            expected.markers.append(m)
        # (compared decoded: rclpy leaves its padding bytes unset; colors are float32)
        theirs = serialize_message(expected)
        ours = cv.markers_to_cdr(specs, 2_000_000_000)
        assert len(ours) == len(theirs)
        assert deserialize_message(ours, MarkerArray) == deserialize_message(theirs,
                                                                             MarkerArray)
    assert [m.type for m in expected.markers] == [Marker.LINE_LIST, Marker.SPHERE_LIST,
                                                  Marker.LINE_STRIP]
    with pytest.raises(ConfigError, match="3 per point"):
        cdr.marker_array(0, [("map", "x", 0, 4, (1, 0, 0), (1, 1, 1, 1), False, [0.0, 1.0])])
