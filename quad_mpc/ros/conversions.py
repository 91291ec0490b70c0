"""The one place where ROS messages and numpy arrays meet.

Every message <-> array conversion of the project lives here (nodes and tools import these
functions; nothing else touches message fields of quad_msgs). Frame conversion (NED -> ENU for
the standard mirror messages) is delegated to :mod:`quad_mpc.frames`.

The lockstep loop's hot messages also go as CDR bytes (``*_to_cdr``, ``*_from_cdr``, packed
and read by :mod:`quad_mpc.cdr`): the same messages as the object conversions give, at a
fraction of the cost (``bench/bench_lockstep.py``).

Inbound conversions validate: wrong sizes, out-of-range indices and non-finite values raise
:class:`quad_sim.errors.ConfigError` with the reason, so a node can log it and keep its last good
data instead of feeding garbage to the estimator or the solver.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from rclpy.serialization import deserialize_message

from quad_mpc import frames
from quad_mpc import cdr
from quad_mpc.stamps import MAX_STAMP_NS, clip, representable
from quad_sim.errors import ConfigError
from quad_sim.state import EULER, NX, POSITION, RATES, VELOCITY

WORLD_NED = "world_ned"
WORLD_ENU = frames.WORLD_ENU   # REP 105 world frame for viewers
BODY_FLU = frames.BODY_FLU     # REP 105 body frame

#: Reject values beyond this magnitude as absurd (positions, rates, ...): far outside anything
#: the simulated vehicle can reach, but well inside float range so arithmetic stays finite.
ABSURD = 1.0e6


# ---------------------------------------------------------------------------- time
def ns_to_time(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time.

    Raises
    ------
    ConfigError
        ``ns`` outside 0..MAX_STAMP_NS: the message setter accepts any Python int, but
        serialization keeps the low 32 bits of ``sec`` (2^31 s would go out as -2^31 s).
    """
    ns = int(ns)
    if not representable(ns):
        raise ConfigError(f"stamp {ns} ns is not representable: allowed 0..{MAX_STAMP_NS} ns "
                          f"(int32 seconds)")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded), the project's exact time representation."""
    return int(round(float(t) * 1e9))


def _finite(name: str, a: np.ndarray, limit: float = ABSURD) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise ConfigError(clip(f"{name} contains non-finite values: {a.tolist()}", 300))
    if np.any(np.abs(a) > limit):
        raise ConfigError(clip(f"{name} has absurd values (|v| > {limit:g}): {a.tolist()}", 300))
    return a


# ---------------------------------------------------------------------------- state
def state_to_msg(x: Sequence[float], stamp_ns: int,
                 rotor_speeds: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
                 run_token: int = 0) -> QuadState:
    """12-element NED/FRD state -> quad_msgs/QuadState (of the run ``run_token``)."""
    s = [float(v) for v in x]
    msg = QuadState()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = WORLD_NED
    msg.run_token = int(run_token)
    msg.position.x, msg.position.y, msg.position.z = s[POSITION]
    msg.velocity.x, msg.velocity.y, msg.velocity.z = s[VELOCITY]
    msg.euler.x, msg.euler.y, msg.euler.z = s[EULER]
    msg.body_rates.x, msg.body_rates.y, msg.body_rates.z = s[RATES]
    msg.rotor_speeds = [float(w) for w in rotor_speeds]
    return msg


def msg_to_state(msg: QuadState) -> np.ndarray:
    """quad_msgs/QuadState -> state (12,), validated finite."""
    x = np.array([msg.position.x, msg.position.y, msg.position.z,
                  msg.velocity.x, msg.velocity.y, msg.velocity.z,
                  msg.euler.x, msg.euler.y, msg.euler.z,
                  msg.body_rates.x, msg.body_rates.y, msg.body_rates.z], dtype=float)
    return _finite("state", x)


# ---------------------------------------------------------------------------- measurement
def measurement_to_msg(indices: Sequence[int], values: Sequence[float],
                       stamp_ns: int, run_token: int = 0, sequence: int = 0) -> Measurement:
    """Measured state components -> quad_msgs/Measurement (number ``sequence`` of the run
    ``run_token``)."""
    msg = Measurement()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = WORLD_NED
    msg.run_token = int(run_token)
    msg.sequence = int(sequence)
    msg.indices = bytes(int(i) for i in indices)
    msg.values = [float(v) for v in values]
    return msg


def msg_to_measurement(msg: Measurement,
                       expected: Sequence[int] | None = None
                       ) -> tuple[tuple[int, ...], np.ndarray]:
    """quad_msgs/Measurement -> (indices, values (k,)), validated.

    Parameters
    ----------
    expected : sequence of int, optional
        The indices the consumer was configured for; a different set is rejected.
    """
    return _checked_measurement(tuple(int(i) for i in msg.indices),
                                np.array(msg.values, dtype=float), expected)


def _checked_measurement(idx: tuple[int, ...], vals: np.ndarray,
                         expected: Sequence[int] | None) -> tuple[tuple[int, ...], np.ndarray]:
    if len(idx) != len(vals):
        raise ConfigError(f"measurement has {len(idx)} indices but {len(vals)} values")
    if not idx:
        raise ConfigError("measurement is empty")
    if any(i < 0 or i >= NX for i in idx) or len(set(idx)) != len(idx):
        raise ConfigError(f"measurement indices must be distinct and in 0..{NX - 1}, got {idx}")
    if expected is not None and idx != tuple(expected):
        raise ConfigError(f"measurement indices {idx} differ from the configured "
                          f"{tuple(expected)}")
    return idx, _finite("measurement", vals)


# ---------------------------------------------------------------------------- control
def control_to_msg(u: Sequence[float], stamp_ns: int, valid_until_ns: int,
                   run_token: int = 0, sequence: int = 0) -> ControlInput:
    """Input (4,) -> quad_msgs/ControlInput answering the measurement stamped ``stamp_ns``
    (command number ``sequence`` of the run ``run_token``)."""
    msg = ControlInput()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = "base_frd"
    msg.run_token, msg.sequence = int(run_token), int(sequence)
    msg.u1, msg.u2, msg.u3, msg.u4 = (float(v) for v in u)
    msg.valid_until = ns_to_time(valid_until_ns)
    return msg


def msg_to_control(msg: ControlInput) -> np.ndarray:
    """quad_msgs/ControlInput -> u (4,), validated finite (bounds are the consumer's job)."""
    return _finite("control", np.array([msg.u1, msg.u2, msg.u3, msg.u4], dtype=float))


# ---------------------------------------------------------------------------- CDR bytes
def state_to_cdr(x: Sequence[float], stamp_ns: int,
                 rotor_speeds: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
                 run_token: int = 0) -> bytes:
    """:func:`state_to_msg` as CDR bytes (``Publisher.publish`` sends them as they are)."""
    return cdr.quad_state(list(map(float, x)), int(stamp_ns), list(map(float, rotor_speeds)),
                          int(run_token), WORLD_NED)


def odometry_to_cdr(x: Sequence[float], stamp_ns: int) -> bytes:
    """:func:`state_to_odometry` as CDR bytes."""
    enu = frames.state_to_enu(x)
    return cdr.odometry(enu["position"].tolist(), enu["orientation"].tolist(),
                        enu["velocity_body"].tolist(), enu["angular_velocity"].tolist(),
                        int(stamp_ns), WORLD_ENU, BODY_FLU)


def body_transform_to_cdr(x: Sequence[float], stamp_ns: int, odom: str,
                          base_link: str) -> bytes:
    """The TF transform ``odom`` -> ``base_link`` of a NED/FRD state (12,) as a
    tf2_msgs/TFMessage in CDR bytes (ENU/FLU: :func:`quad_mpc.frames.body_pose_enu`)."""
    translation, rotation = frames.body_pose_enu(x)
    return cdr.tf_message(int(stamp_ns), odom, base_link, translation.tolist(),
                          rotation.tolist())


def static_transforms(odom: str) -> TFMessage:
    """The static part of a vehicle's TF tree: ``map`` -> ``odom``, the identity (the simulated
    odometry is the true state), stamped at t = 0."""
    t = TransformStamped()
    t.header.frame_id = WORLD_ENU
    t.child_frame_id = odom
    t.transform.rotation.w = 1.0
    return TFMessage(transforms=[t])


def diagnostics_to_msg(statuses: Sequence, stamp_ns: int) -> DiagnosticArray:
    """:class:`quad_mpc.diagnostics.Status` entries -> diagnostic_msgs/DiagnosticArray."""
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.status = [DiagnosticStatus(level=bytes([int(s.level)]), name=s.name,
                                   message=s.message, hardware_id=s.hardware_id,
                                   values=[KeyValue(key=k, value=v) for k, v in s.values])
                  for s in statuses]
    return msg


#: visualization_msgs/Marker type of each :class:`quad_mpc.markers.MarkerSpec` kind.
MARKER_TYPES = {"line_strip": Marker.LINE_STRIP, "line_list": Marker.LINE_LIST,
                "sphere_list": Marker.SPHERE_LIST}


def markers_to_cdr(specs: Sequence, stamp_ns: int) -> bytes:
    """:class:`quad_mpc.markers.MarkerSpec` entries -> visualization_msgs/MarkerArray as CDR
    bytes (ADD, identity pose, no lifetime: each stays until its namespace's next message)."""
    return cdr.marker_array(int(stamp_ns), [
        (s.frame_id, s.ns, int(s.id), MARKER_TYPES[s.kind], tuple(map(float, s.scale)),
         tuple(map(float, s.color)), s.frame_locked,
         np.asarray(s.points, dtype=float).ravel().tolist()) for s in specs])


def clock_to_cdr(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``stamp_ns`` as CDR bytes."""
    return cdr.clock(int(stamp_ns))


def measurement_to_cdr(indices: bytes, values: Sequence[float], stamp_ns: int,
                       run_token: int = 0, sequence: int = 0) -> bytes:
    """:func:`measurement_to_msg` as CDR bytes (``indices``: one byte each, e.g.
    ``bytes(sensor.indices)``)."""
    return cdr.measurement(indices, list(map(float, values)), int(stamp_ns), int(run_token),
                           int(sequence), WORLD_NED)


def control_to_cdr(u: Sequence[float], stamp_ns: int, valid_until_ns: int,
                   run_token: int = 0, sequence: int = 0, frame_id: str = "base_frd") -> bytes:
    """:func:`control_to_msg` as CDR bytes (``frame_id``: the header's)."""
    return cdr.control(list(map(float, u)), int(stamp_ns), int(valid_until_ns),
                       int(run_token), int(sequence), frame_id)


def pose_stamped_enu_cdr(position_ned: Sequence[float], yaw_ned: float, stamp_ns: int) -> bytes:
    """:func:`pose_stamped_enu` as CDR bytes."""
    return cdr.pose_stamped(int(stamp_ns), frames.ned_to_enu(position_ned).tolist(),
                            frames.attitude_ned_to_enu(0.0, 0.0, float(yaw_ned)).tolist(),
                            WORLD_ENU)


def path_enu_cdr(positions_ned: np.ndarray, yaws_ned: Sequence[float] | None,
                 stamps_ns: Sequence[int], frame_stamp_ns: int) -> bytes:
    """:func:`path_enu` as CDR bytes."""
    pos = frames.ned_to_enu(np.asarray(positions_ned, dtype=float).reshape(-1, 3)).tolist()
    yaws = np.zeros(len(pos)) if yaws_ned is None else np.asarray(yaws_ned, dtype=float)
    quats = frames.yaw_ned_to_enu_quaternions(yaws).tolist()
    return cdr.path(int(frame_stamp_ns), [int(s) for s in stamps_ns], pos, quats, WORLD_ENU)


def status_to_cdr(stamp_ns: int, **fields) -> bytes:
    """:func:`status_to_msg` as CDR bytes."""
    return cdr.mpc_status(int(stamp_ns), **fields)


def clock_from_cdr(data: bytes) -> int:
    """A raw rosgraph_msgs/Clock (CDR bytes) -> its time [ns]. Raises ConfigError if the
    bytes are malformed."""
    if cdr.little_endian(data):
        return cdr.read_clock(data)
    return time_to_ns(_deserialized(data, Clock).clock)


def control_from_cdr(data: bytes) -> cdr.Control:
    """A raw quad_msgs/ControlInput (CDR bytes) -> its fields; u not yet validated
    (:func:`control_values`). Raises ConfigError if the bytes are malformed."""
    if cdr.little_endian(data):
        return cdr.Control.read(data)
    return cdr.Control.of(_deserialized(data, ControlInput))


def control_values(control: cdr.Control) -> np.ndarray:
    """The input (4,) of a received control, validated finite (as :func:`msg_to_control`)."""
    return _finite("control", np.array(control.u, dtype=float))


def measurement_from_cdr(data: bytes) -> cdr.MeasurementData:
    """A raw quad_msgs/Measurement (CDR bytes) -> its fields, not yet validated
    (:func:`measurement_values`). Raises ConfigError if the bytes are malformed."""
    if cdr.little_endian(data):
        return cdr.MeasurementData.read(data)
    return cdr.MeasurementData.of(_deserialized(data, Measurement))


def measurement_values(m: cdr.MeasurementData, expected: Sequence[int] | None = None
                       ) -> tuple[tuple[int, ...], np.ndarray]:
    """(indices, values (k,)) of a received measurement, validated as by
    :func:`msg_to_measurement`."""
    return _checked_measurement(tuple(m.indices), np.array(m.values, dtype=float), expected)


def _deserialized(data: bytes, kind):
    """Bytes in another CDR encoding (e.g. big endian): rclpy reads them."""
    try:
        return deserialize_message(data, kind)
    except Exception as exc:   # rclpy raises plain exceptions of several kinds here
        raise ConfigError(clip(f"malformed {kind.__name__} ({len(data)} bytes): {exc}",
                               300)) from None


# ---------------------------------------------------------------------------- reference
def reference_to_msg(traj, start_time_ns: int, revision: int = 0, effective_time: float = 0.0,
                     name: str = "", spec_yaml: str = "") -> ReferenceTrajectory:
    """A :class:`quad_mpc.trajectories.SampledTrajectory` -> quad_msgs/ReferenceTrajectory."""
    msg = ReferenceTrajectory()
    msg.header.stamp = ns_to_time(start_time_ns)
    msg.header.frame_id = WORLD_NED
    msg.start_time = ns_to_time(start_time_ns)
    msg.revision = int(revision)
    msg.effective_time = float(effective_time)
    msg.name = name
    msg.spec_yaml = spec_yaml
    msg.t0 = float(traj.t0)
    msg.dt = float(traj.dt)
    pos = np.ascontiguousarray(traj.positions, dtype=float)
    msg.x, msg.y, msg.z = pos[:, 0].tolist(), pos[:, 1].tolist(), pos[:, 2].tolist()
    msg.yaw = np.asarray(traj.yaws, dtype=float).tolist()
    if traj.velocities is not None:
        vel = np.asarray(traj.velocities, dtype=float)
        msg.vx, msg.vy, msg.vz = vel[:, 0].tolist(), vel[:, 1].tolist(), vel[:, 2].tolist()
    return msg


def msg_to_reference(msg: ReferenceTrajectory):
    """quad_msgs/ReferenceTrajectory -> (SampledTrajectory, start_time_ns), validated."""
    from quad_mpc.trajectories import SampledTrajectory  # local: keeps import light for tools

    n = len(msg.x)
    if n == 0:
        raise ConfigError("reference trajectory has no samples")
    if len(msg.y) != n or len(msg.z) != n or len(msg.yaw) != n:
        raise ConfigError(f"reference arrays differ in length: x {n}, y {len(msg.y)}, "
                          f"z {len(msg.z)}, yaw {len(msg.yaw)}")
    nv = (len(msg.vx), len(msg.vy), len(msg.vz))
    if nv != (0, 0, 0) and nv != (n, n, n):
        raise ConfigError(f"reference velocities must be empty or of length {n}, got {nv}")
    if not (np.isfinite(msg.dt) and msg.dt > 0.0 and np.isfinite(msg.t0)):
        raise ConfigError(f"reference grid needs finite t0 and dt > 0, got t0={msg.t0}, "
                          f"dt={msg.dt}")
    pos = _finite("reference position", np.column_stack(
        [np.asarray(msg.x, float), np.asarray(msg.y, float), np.asarray(msg.z, float)]))
    yaw = _finite("reference yaw", np.asarray(msg.yaw, dtype=float))
    vel = None
    if nv[0]:
        vel = _finite("reference velocity", np.column_stack(
            [np.asarray(msg.vx, float), np.asarray(msg.vy, float), np.asarray(msg.vz, float)]))
    traj = SampledTrajectory(float(msg.t0), float(msg.dt), pos, yaw, vel)
    return traj, time_to_ns(msg.start_time)


# ---------------------------------------------------------------------------- status
def status_to_msg(stamp_ns: int, **fields) -> MpcStatus:
    """Build quad_msgs/MpcStatus from keyword fields named as in the message."""
    msg = MpcStatus()
    msg.header.stamp = ns_to_time(stamp_ns)
    for key, value in fields.items():
        if key == "disturbance_estimate":
            value = [float(v) for v in value]
        setattr(msg, key, value)
    return msg


def status_to_dict(msg: MpcStatus) -> dict:
    """quad_msgs/MpcStatus -> the fields a viewer plots (``t`` = stamp [s], times in s)."""
    return {"t": time_to_ns(msg.header.stamp) * 1e-9, "solve_time": float(msg.solve_time),
            "step_time": float(msg.step_time), "iterations": int(msg.iterations),
            "mode": int(msg.mode), "mode_text": str(msg.mode_text),
            "fallback": bool(msg.fallback)}


# ---------------------------------------------------------------------------- ENU mirrors
def state_to_odometry(x: Sequence[float], stamp_ns: int) -> Odometry:
    """NED/FRD state -> nav_msgs/Odometry in ENU (``map``) with FLU child frame (REP 103/105)."""
    enu = frames.state_to_enu(x)
    msg = Odometry()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = WORLD_ENU
    msg.child_frame_id = BODY_FLU
    p, q = enu["position"], enu["orientation"]
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = p.tolist()
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q.tolist()
    v, w = enu["velocity_body"], enu["angular_velocity"]
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = v.tolist()
    msg.twist.twist.angular.x, msg.twist.twist.angular.y, msg.twist.twist.angular.z = w.tolist()
    return msg


def pose_stamped_enu(position_ned: Sequence[float], yaw_ned: float, stamp_ns: int) -> PoseStamped:
    """A NED position + yaw -> geometry_msgs/PoseStamped in ENU (level attitude)."""
    msg = PoseStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = WORLD_ENU
    p = frames.ned_to_enu(position_ned)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p.tolist()
    q = frames.attitude_ned_to_enu(0.0, 0.0, float(yaw_ned))
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = q.tolist()
    return msg


def path_enu(positions_ned: np.ndarray, yaws_ned: Sequence[float] | None,
             stamps_ns: Sequence[int], frame_stamp_ns: int, out: Path | None = None) -> Path:
    """NED positions (n, 3) -> nav_msgs/Path in ENU.

    ``out``, a Path of as many poses returned before, is refilled in place and returned: its
    message objects are reused (a fifth of the cost of new ones for a 31-pose plan;
    ``publish`` serializes a message at once, so a published one may be refilled).
    """
    pos = frames.ned_to_enu(np.asarray(positions_ned, dtype=float).reshape(-1, 3)).tolist()
    yaws = np.zeros(len(pos)) if yaws_ned is None else np.asarray(yaws_ned, dtype=float)
    quats = frames.yaw_ned_to_enu_quaternions(yaws).tolist()
    stamps = [int(s) for s in stamps_ns]
    if not all(representable(s) for s in stamps):
        ns_to_time(next(s for s in stamps if not representable(s)))   # raises ConfigError
    if out is not None and len(out.poses) == len(pos) == len(stamps):
        out.header.stamp = ns_to_time(frame_stamp_ns)
        for pose, p, q, s in zip(out.poses, pos, quats, stamps):
            t = pose.header.stamp
            t.sec, t.nanosec = divmod(s, 1_000_000_000)
            pt, o = pose.pose.position, pose.pose.orientation
            pt.x, pt.y, pt.z = p
            o.x, o.y, o.z, o.w = q
        return out
    msg = Path()
    msg.header.stamp = ns_to_time(frame_stamp_ns)
    msg.header.frame_id = WORLD_ENU
    poses = []
    for p, q, s in zip(pos, quats, stamps):
        pose = PoseStamped()
        pose.header.stamp = ns_to_time(s)
        pose.header.frame_id = WORLD_ENU
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        poses.append(pose)
    msg.poses = poses
    return msg


def pose_to_arrays(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """geometry_msgs/PoseStamped -> (position (3,) [m], quaternion (4,) xyzw), frame as given."""
    p, o = msg.pose.position, msg.pose.orientation
    return (_finite("pose position", np.array([p.x, p.y, p.z], dtype=float)),
            _finite("pose orientation", np.array([o.x, o.y, o.z, o.w], dtype=float)))


def path_to_arrays(msg: Path) -> tuple[np.ndarray, np.ndarray]:
    """nav_msgs/Path -> (positions (n, 3) [m], quaternions (n, 4) xyzw), validated finite."""
    n = len(msg.poses)
    pos, quat = np.empty((n, 3)), np.empty((n, 4))
    for i, pose in enumerate(msg.poses):
        p, o = pose.pose.position, pose.pose.orientation
        pos[i] = (p.x, p.y, p.z)
        quat[i] = (o.x, o.y, o.z, o.w)
    return _finite("path positions", pos), _finite("path orientations", quat)
