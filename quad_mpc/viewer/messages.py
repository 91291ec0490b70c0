"""Foxglove messages of the live view, built from arrays (ENU world, FLU body, times in ns).

ROS-free: ``viewer_node`` converts its ROS messages to arrays with
:mod:`quad_mpc.ros.conversions` / :mod:`quad_mpc.frames`, and these functions turn the arrays
into the Foxglove SDK's well-known schemas (protobuf on the wire), which the 3D panel draws.
Streams with no Foxglove schema (controls, solver status) are JSON with the schemas below.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from foxglove.messages import (Color, CylinderPrimitive, FrameTransform, FrameTransforms,
                               LinePrimitive, LinePrimitiveLineType, Point3, Pose, PoseInFrame,
                               PosesInFrame, Quaternion, SceneEntity, SceneUpdate, Timestamp,
                               Vector3)

from quad_mpc.viewer.scene import BodyGeometry

ARM_COLOR = Color(r=0.15, g=0.15, b=0.15, a=1.0)
#: Front rotor red, the others grey: the heading is visible at a glance.
ROTOR_COLORS = (Color(r=0.9, g=0.2, b=0.2, a=0.8),) + (Color(r=0.6, g=0.6, b=0.65, a=0.8),) * 3
#: Rotor discs are drawn this thick [m].
ROTOR_THICKNESS = 0.01

CONTROL_SCHEMA = {
    "title": "quad_mpc.Control",
    "type": "object",
    "description": "Control input (quad_msgs/ControlInput): u1 thrust [N], u2 roll and u3 pitch "
                   "thrust differences [N], u4 yaw moment [N m].",
    "properties": {k: {"type": "number"} for k in ("t", "u1", "u2", "u3", "u4")},
}
STATUS_SCHEMA = {
    "title": "quad_mpc.MpcStatus",
    "type": "object",
    "description": "Controller step status (subset of quad_msgs/MpcStatus); times in s.",
    "properties": {"t": {"type": "number"}, "solve_time": {"type": "number"},
                   "step_time": {"type": "number"}, "iterations": {"type": "integer"},
                   "mode": {"type": "integer"}, "mode_text": {"type": "string"},
                   "fallback": {"type": "boolean"}},
}


def timestamp(t_ns: int) -> Timestamp:
    """Integer nanoseconds -> Foxglove Timestamp."""
    return Timestamp(sec=int(t_ns) // 1_000_000_000, nsec=int(t_ns) % 1_000_000_000)


def _pose(position: Sequence[float], quat: Sequence[float]) -> Pose:
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quat)
    return Pose(position=Vector3(x=x, y=y, z=z),
                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def frame_transform(t_ns: int, parent: str, child: str, position: Sequence[float],
                    quat: Sequence[float]) -> FrameTransforms:
    """The pose of ``child`` in ``parent``: position (3,) [m], quaternion (4,) xyzw."""
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quat)
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=timestamp(t_ns), parent_frame_id=parent, child_frame_id=child,
        translation=Vector3(x=x, y=y, z=z), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw))])


def pose_in_frame(t_ns: int, frame: str, position: Sequence[float],
                  quat: Sequence[float]) -> PoseInFrame:
    """One pose (position (3,) [m], quaternion (4,) xyzw) in ``frame``."""
    return PoseInFrame(timestamp=timestamp(t_ns), frame_id=frame, pose=_pose(position, quat))


def poses_in_frame(t_ns: int, frame: str, positions: np.ndarray,
                   quats: np.ndarray | None = None) -> PosesInFrame:
    """A path: positions (n, 3) [m] with orientations (n, 4) xyzw (identity if None)."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(pos), 1)) if quats is None else np.asarray(quats)
    return PosesInFrame(timestamp=timestamp(t_ns), frame_id=frame,
                        poses=[_pose(p, o) for p, o in zip(pos.tolist(), q.tolist())])


def body_scene(geometry: BodyGeometry, frame: str, t_ns: int, entity_id: str) -> SceneUpdate:
    """The vehicle drawn in its body frame (arms as lines, rotors as discs), frame-locked so it
    follows the frame's transform."""
    arm = LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.02,
                        color=ARM_COLOR, points=[Point3(x=a, y=b, z=c) for a, b, c in
                                                 geometry.arms.reshape(-1, 3).tolist()])
    d = 2.0 * geometry.rotor_radius
    rotors = [CylinderPrimitive(pose=_pose(c, (0.0, 0.0, 0.0, 1.0)),
                                size=Vector3(x=d, y=d, z=ROTOR_THICKNESS),
                                bottom_scale=1.0, top_scale=1.0, color=color)
              for c, color in zip(geometry.rotors.tolist(), ROTOR_COLORS)]
    entity = SceneEntity(timestamp=timestamp(t_ns), frame_id=frame, id=entity_id,
                         frame_locked=True, lines=[arm], cylinders=rotors)
    return SceneUpdate(entities=[entity])

