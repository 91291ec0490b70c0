"""What the live view draws, computed without ROS or Foxglove: the viewer's channel table, the
vehicle's body geometry and the decimation of paths.

All geometry here is ENU world / FLU body (REP 103), the frames Foxglove's 3D panel expects;
NED states are converted with :mod:`quad_mpc.frames` before they reach this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_mpc.frames import vehicle_frames
from quad_mpc.topics import NAMESPACE, topics_in
from quad_sim.errors import ConfigError

#: The viewer's own channels, relative to the vehicle namespace.
_OWN = {"pose": "viewer/pose", "body": "viewer/body", "flown_path": "viewer/flown_path"}
#: The channels that carry a ROS topic's stream, by topic role.
_FORWARDED = ("reference_path", "predicted_path", "setpoint", "control", "status")


def channels(namespace: str = NAMESPACE) -> dict[str, str]:
    """Role -> Foxglove channel (topic) name ``viewer_node`` serves for the vehicle of
    ``namespace`` (``/tf`` is shared by every vehicle).

    Channels that carry the same stream as a ROS topic keep its name, so a layout's plots read
    alike live and from a bag; the rest are the viewer's own (body pose, body drawing, flown
    path), in the vehicle's namespace too."""
    topics = topics_in(namespace)
    ns = namespace.rstrip("/")
    return {"tf": "/tf", **{k: f"{ns}/{v}" for k, v in _OWN.items()},
            **{k: topics[k] for k in _FORWARDED}}


def body_frame(namespace: str) -> str:
    """The body frame of a fleet's vehicle: ``<vehicle>/base_link`` (one TF tree, one body
    frame per vehicle: :func:`quad_mpc.frames.vehicle_frames`, the simulator's /tf too)."""
    return vehicle_frames(namespace)[1]


CHANNELS: dict[str, str] = channels()
"""Role -> Foxglove channel name for the default vehicle (``/quad/viewer/pose``, ...)."""

#: Rotor directions in body FLU of the '+' configuration: 1 front, 2 right, 3 back, 4 left
#: (quad_msgs/QuadState), i.e. +x, -y, -x, +y.
ROTOR_DIRECTIONS_FLU = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0],
                                 [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

#: Rotor disc radius as a fraction of the arm length when none is given: a drawing choice (the
#: paper's vehicle gives no propeller size), leaving a gap between neighbouring discs
#: (their centres are sqrt(2) l apart).
DEFAULT_ROTOR_FRACTION = 0.4


@dataclass(frozen=True)
class BodyGeometry:
    """The drawing of one '+' quadcopter in its body frame (FLU, metres).

    Attributes
    ----------
    arm_length : float
        Centre of mass to rotor axis [m].
    rotor_radius : float
        Rotor disc radius [m].
    rotors : ndarray, shape (4, 3)
        Rotor centres 1..4 (front, right, back, left) [m].
    arms : ndarray, shape (2, 2, 3)
        The two arms as segments (front-back, right-left), each (start, end) [m].
    """

    arm_length: float
    rotor_radius: float
    rotors: np.ndarray
    arms: np.ndarray


def body_geometry(arm_length: float, rotor_radius: float | None = None) -> BodyGeometry:
    """The body drawing of a '+' quadcopter with arms of ``arm_length``.

    Parameters
    ----------
    arm_length : float
        Distance from the centre of mass to each rotor axis [m], > 0 (VehicleParams.arm_length).
    rotor_radius : float, optional
        Rotor disc radius [m], in (0, arm_length]; default ``DEFAULT_ROTOR_FRACTION`` times
        the arm length.

    Raises
    ------
    ConfigError
        A length is not finite and positive, or the rotor is larger than the arm.
    """
    if not (math.isfinite(arm_length) and arm_length > 0.0):
        raise ConfigError(f"arm_length must be a finite length > 0 m, got {arm_length}")
    radius = DEFAULT_ROTOR_FRACTION * arm_length if rotor_radius is None else rotor_radius
    if not (math.isfinite(radius) and 0.0 < radius <= arm_length):
        raise ConfigError(f"rotor_radius must be in (0, arm_length = {arm_length}] m, "
                          f"got {radius}")
    rotors = arm_length * ROTOR_DIRECTIONS_FLU
    arms = np.stack([rotors[[0, 2]], rotors[[1, 3]]])
    return BodyGeometry(float(arm_length), float(radius), rotors, arms)


def decimate(points: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` evenly spread rows of ``points``, first and last kept.

    Parameters
    ----------
    points : ndarray, shape (n, d)
    max_points : int
        >= 2.

    Returns
    -------
    ndarray of int, shape (min(n, max_points),), increasing.
    """
    if max_points < 2:
        raise ConfigError(f"max_points must be >= 2, got {max_points}")
    n = len(points)
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_points)).astype(int))


class Trail:
    """The flown path, decimated as it grows: a point is kept when it is ``spacing`` from the
    last kept one; when ``max_points`` are kept, every other one is dropped, so the whole flight
    stays drawn at a coarser resolution and memory stays bounded.

    Parameters
    ----------
    spacing : float
        Minimum distance between kept points [m], >= 0 (0 keeps every point until full).
    max_points : int
        Bound on the kept points, >= 4.
    """

    def __init__(self, spacing: float = 0.05, max_points: int = 4000) -> None:
        if not (math.isfinite(spacing) and spacing >= 0.0):
            raise ConfigError(f"trail spacing must be a finite distance >= 0 m, got {spacing}")
        if max_points < 4:
            raise ConfigError(f"trail max_points must be >= 4, got {max_points}")
        self.spacing = float(spacing)
        self.max_points = int(max_points)
        self._kept: list[np.ndarray] = []
        self._head: np.ndarray | None = None

    def append(self, position: np.ndarray) -> bool:
        """Add the vehicle's position (3,) [m]; returns True if it was kept (not just the head)."""
        p = np.asarray(position, dtype=float).reshape(3)
        self._head = p
        if self._kept and np.linalg.norm(p - self._kept[-1]) < self.spacing:
            return False
        self._kept.append(p)
        if len(self._kept) > self.max_points:
            # Halve: keep every other point, and the newest, so the trail still ends here.
            self._kept = self._kept[:-1:2] + [self._kept[-1]]
        return True

    def points(self) -> np.ndarray:
        """The trail (m, 3) [m], oldest first, ending at the latest position."""
        pts = list(self._kept)
        if self._head is not None and (not pts or not np.array_equal(pts[-1], self._head)):
            pts.append(self._head)
        return np.array(pts).reshape(-1, 3)

    def clear(self) -> None:
        """Forget the trail (a new run started)."""
        self._kept.clear()
        self._head = None
