"""What every ROS viewer draws of a vehicle, as ``visualization_msgs/Marker`` contents, without
ROS: the body (in ``<vehicle>/base_link``, placed by TF), and the reference, flown and
predicted paths (line strips in ``map``, ENU).

Each vehicle's markers go on its ``markers`` topic (``/quad/markers``, latched: every publisher's
last message reaches a late viewer): the simulator publishes the body with the flown path, the
reference node the reference, the controller its prediction. Marker namespaces (``ns``) name the
parts, so a viewer can toggle each: :data:`NS_BODY`, :data:`NS_FLOWN`, :data:`NS_REFERENCE`,
:data:`NS_PREDICTED`. A message replaces its namespace's markers (same ids).

Examples
--------
>>> from quad_mpc.markers import body_markers, path_marker, NS_FLOWN
>>> [m.kind for m in body_markers("quad/base_link", arm_length=0.23)]
['line_list', 'sphere_list']
>>> m = path_marker(NS_FLOWN, np.zeros((3, 3)))
>>> m.frame_id, m.points.shape
('map', (3, 3))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_mpc.frames import WORLD_ENU, ned_to_enu
from quad_mpc.viewer.scene import body_geometry

NS_BODY = "body"
NS_FLOWN = "flown_path"
NS_REFERENCE = "reference_path"
NS_PREDICTED = "predicted_path"

#: RGBA of each part (a drawing choice).
COLORS = {NS_BODY: (0.2, 0.2, 0.2, 1.0), "rotors": (0.1, 0.4, 0.9, 0.6),
          NS_FLOWN: (0.1, 0.4, 0.9, 1.0), NS_REFERENCE: (0.1, 0.7, 0.2, 1.0),
          NS_PREDICTED: (1.0, 0.5, 0.0, 1.0)}
#: Line width of the paths [m].
PATH_WIDTH = 0.03
#: [m] arm thickness and rotor disc thickness of the body drawing.
ARM_WIDTH = 0.02
DISC_THICKNESS = 0.01
#: The simulator republishes the flown path this often [simulated s].
FLOWN_PERIOD = 1.0
#: The controller publishes its predicted path as a marker at most this often [simulated s]
#: (``/quad/mpc/predicted_path`` keeps its own ``predicted_path_period``).
PREDICTED_PERIOD = 0.5
#: Bound on the flown path's points (halved at coarser spacing when reached).
FLOWN_MAX_POINTS = 1000


@dataclass(frozen=True)
class MarkerSpec:
    """The fields of one ``visualization_msgs/Marker`` that quad_mpc sets.

    Attributes
    ----------
    ns : str
        Marker namespace (the part drawn).
    id : int
        Id within ``ns``.
    kind : str
        ``"line_strip"``, ``"line_list"`` or ``"sphere_list"``.
    frame_id : str
        Frame of ``points`` (``map`` or ``<vehicle>/base_link``).
    points : ndarray, shape (n, 3)
        Points [m] in ``frame_id``.
    scale : tuple of 3 float
        Line width (x) or sphere size (x, y, z) [m].
    color : tuple of 4 float
        RGBA in [0, 1].
    frame_locked : bool
        Re-transformed with the frame as it moves (the body).
    """

    ns: str
    id: int
    kind: str
    frame_id: str
    points: np.ndarray
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]
    frame_locked: bool = False


def body_markers(frame_id: str, arm_length: float) -> list[MarkerSpec]:
    """The '+' quadcopter in its body frame ``frame_id`` (FLU): the arms as a line list and the
    rotor discs as flat spheres (:func:`quad_mpc.viewer.scene.body_geometry`)."""
    geo = body_geometry(arm_length)
    d = 2.0 * geo.rotor_radius
    return [
        MarkerSpec(NS_BODY, 0, "line_list", frame_id, geo.arms.reshape(-1, 3),
                   (ARM_WIDTH, 0.0, 0.0), COLORS[NS_BODY], frame_locked=True),
        MarkerSpec(NS_BODY, 1, "sphere_list", frame_id, geo.rotors, (d, d, DISC_THICKNESS),
                   COLORS["rotors"], frame_locked=True),
    ]


def path_marker(ns: str, points_enu: np.ndarray, frame_id: str = WORLD_ENU) -> MarkerSpec:
    """A path as a line strip in ``frame_id`` (ENU points (n, 3) [m]), colored by part."""
    pts = np.asarray(points_enu, dtype=float).reshape(-1, 3)
    return MarkerSpec(ns, 0, "line_strip", frame_id, pts, (PATH_WIDTH, 0.0, 0.0), COLORS[ns])


def path_marker_ned(ns: str, positions_ned: np.ndarray) -> MarkerSpec:
    """:func:`path_marker` of NED positions (n, 3) [m] (reference samples, a prediction)."""
    return path_marker(ns, ned_to_enu(np.asarray(positions_ned, dtype=float).reshape(-1, 3)))
