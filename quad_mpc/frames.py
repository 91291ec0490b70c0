"""The one place where the paper's frames (world NED, body FRD) meet REP 103 (ENU, FLU).

The core, the quad_msgs messages and every computation use NED/FRD with ZYX Euler angles.
Standard messages for ecosystem tools (``nav_msgs/Odometry``, ``nav_msgs/Path``,
``geometry_msgs/PoseStamped``) are ENU/FLU; they are produced only through these functions.

    ENU position = (y_ned, x_ned, -z_ned)            (east, north, up)
    R_enu_flu    = T R_ned_frd F,  T = [[0,1,0],[1,0,0],[0,0,-1]],  F = diag(1, -1, -1)
    omega_flu    = (p, -q, -r)
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quad_sim.dynamics import rotation_matrix
from quad_sim.state import POSITION, RATES, VELOCITY

SAFE_STOP_FRAME = "safe_stop"
"""``header.frame_id`` of the controller's final command on shutdown: it answers no
measurement (analysis leaves it out), and it tells the simulator that the controller stopped on
purpose rather than died."""

WORLD_ENU = "map"
"""``frame_id`` of the ENU world in standard messages and the live view (REP 105)."""
BODY_FLU = "base_link"
"""``frame_id`` of the FLU body (REP 105)."""
ODOM_ENU = "odom"
"""The vehicle's odometry frame (REP 105): ENU, at the ``map`` origin (the simulated odometry
is the true state, so it neither drifts nor jumps)."""

#: NED -> ENU axis swap (a symmetric involution: also ENU -> NED).
T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FLU <-> FRD body axis flip (also an involution).
F_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def ned_to_enu(v: Sequence[float]) -> np.ndarray:
    """Convert world vectors (position or velocity) from NED to ENU.

    Parameters
    ----------
    v : array_like, shape (3,) or (n, 3)

    Returns
    -------
    ndarray, same shape: (east, north, up).
    """
    a = np.asarray(v, dtype=float)
    return a[..., [1, 0, 2]] * np.array([1.0, 1.0, -1.0])


def enu_to_ned(v: Sequence[float]) -> np.ndarray:
    """Inverse of :func:`ned_to_enu` (the map is its own inverse)."""
    return ned_to_enu(v)


def frd_to_flu(w: Sequence[float]) -> np.ndarray:
    """Body vectors (rates, forces) from FRD to FLU: (x, -y, -z); shape (3,) or (n, 3)."""
    a = np.asarray(w, dtype=float)
    return a * np.array([1.0, -1.0, -1.0])


def quaternion_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a proper rotation matrix (3, 3)."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    # Shepperd's method: branch on the largest diagonal term for numerical accuracy.
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return -quat if quat[3] < 0.0 else quat


def matrix_from_quaternion(quat: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (x, y, z, w) (normalised first)."""
    x, y, z, w = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def attitude_ned_to_enu(phi: float, theta: float, psi: float) -> np.ndarray:
    """Orientation of body FLU in world ENU as a quaternion (x, y, z, w) from NED/FRD ZYX Euler."""
    return quaternion_from_matrix(T_NED_ENU @ rotation_matrix(phi, theta, psi) @ F_FRD_FLU)


def euler_from_enu_quaternion(quat: Sequence[float]) -> tuple[float, float, float]:
    """Inverse of :func:`attitude_ned_to_enu`: NED/FRD ZYX Euler (phi, theta, psi) [rad]."""
    r = T_NED_ENU @ matrix_from_quaternion(quat) @ F_FRD_FLU
    theta = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    phi = math.atan2(r[2, 1], r[2, 2])
    psi = math.atan2(r[1, 0], r[0, 0])
    return phi, theta, psi


def yaw_ned_to_enu_quaternions(yaws: Sequence[float]) -> np.ndarray:
    """Level attitudes with NED yaws -> ENU/FLU quaternions (x, y, z, w), shape (n, 4).

    For roll = pitch = 0 the ENU/FLU attitude is a pure yaw of pi/2 - psi about up; this is the
    vectorized special case of :func:`attitude_ned_to_enu` (used for paths).
    """
    half = 0.5 * (0.5 * math.pi - np.asarray(yaws, dtype=float))
    q = np.zeros((half.size, 4))
    q[:, 2], q[:, 3] = np.sin(half), np.cos(half)
    q[q[:, 3] < 0.0] *= -1.0
    return q


def state_to_enu(x: Sequence[float]) -> dict[str, np.ndarray]:
    """Everything a ``nav_msgs/Odometry`` (ENU world, FLU child frame) needs from a NED state.

    Parameters
    ----------
    x : array_like, shape (12,)
        NED/FRD state (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r).

    Returns
    -------
    dict with ``position`` (3,) ENU [m], ``orientation`` (4,) quaternion xyzw of FLU in ENU,
    ``velocity_world`` (3,) ENU [m/s], ``velocity_body`` (3,) FLU [m/s] (Odometry's twist is in the
    child frame), ``angular_velocity`` (3,) FLU [rad/s].
    """
    s = np.asarray(x, dtype=float)
    rot = T_NED_ENU @ rotation_matrix(s[6], s[7], s[8]) @ F_FRD_FLU
    v_enu = ned_to_enu(s[VELOCITY])
    return {
        "position": ned_to_enu(s[POSITION]),
        "orientation": quaternion_from_matrix(rot),
        "velocity_world": v_enu,
        "velocity_body": rot.T @ v_enu,
        "angular_velocity": frd_to_flu(s[RATES]),
    }


def vehicle_frames(namespace: str) -> tuple[str, str]:
    """The vehicle's TF frames ``(<vehicle>/odom, <vehicle>/base_link)`` (REP 105), prefixed
    with the vehicle name of its namespace (``/uav2`` -> ``uav2/odom``; the root namespace ``/``
    -> ``odom``), so that every vehicle of a fleet has its own tree under ``map``.

    >>> vehicle_frames("/quad")
    ('quad/odom', 'quad/base_link')
    """
    prefix = namespace.strip("/")   # one name token (quad_mpc.topics.VEHICLE_NAME)
    prefix = f"{prefix}/" if prefix else ""
    return f"{prefix}{ODOM_ENU}", f"{prefix}{BODY_FLU}"


def body_pose_enu(x: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The pose of the FLU body in ENU: the TF transform ``<vehicle>/odom`` ->
    ``<vehicle>/base_link`` of a NED/FRD state.

    Parameters
    ----------
    x : array_like, shape (12,)
        NED/FRD state (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r).

    Returns
    -------
    translation : ndarray, shape (3,)
        ENU position [m].
    rotation : ndarray, shape (4,)
        Quaternion (x, y, z, w) of FLU in ENU, as :func:`state_to_enu`'s ``orientation``.
    """
    s = np.asarray(x, dtype=float)
    return ned_to_enu(s[POSITION]), attitude_ned_to_enu(s[6], s[7], s[8])
