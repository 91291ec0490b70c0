"""Publishing a vehicle's markers (:mod:`quad_mpc.markers`) on its latched ``markers`` topic."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from quad_mpc import frames, markers
from quad_mpc.markers import NS_PREDICTED, NS_REFERENCE, PREDICTED_PERIOD
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import LATCHED
from quad_mpc.topics import NAMES
from quad_mpc.viewer.scene import Trail


class MarkerPublisher:
    """A node's publisher of marker arrays on ``markers`` (relative: in its namespace)."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.pub = node.create_publisher(MarkerArray, NAMES["markers"], LATCHED)

    def publish(self, specs: Sequence[markers.MarkerSpec], stamp_ns: int | None = None) -> None:
        """Publish ``specs`` stamped ``stamp_ns`` (default: the node's clock now)."""
        if stamp_ns is None:
            stamp_ns = self.node.get_clock().now().nanoseconds
        self.pub.publish(cv.markers_to_cdr(specs, stamp_ns))


class PathMarkers(MarkerPublisher):
    """One path of the vehicle (namespace ``ns``: :data:`NS_REFERENCE`, :data:`NS_PREDICTED`)
    as a line strip in ``map``, at most once per ``period`` [s] of the stamps (0: every
    call)."""

    def __init__(self, node: Node, ns: str, period: float = 0.0) -> None:
        super().__init__(node)
        self.ns = ns
        self.period_ns = round(period * 1e9)
        self.published_ns: int | None = None

    def publish_path(self, positions_ned: np.ndarray, stamp_ns: int | None = None) -> None:
        """Publish the path through NED positions (n, 3) [m] (unless one went out less than
        ``period`` before ``stamp_ns``)."""
        if stamp_ns is not None and self.published_ns is not None and \
                0 <= stamp_ns - self.published_ns < self.period_ns:
            return
        self.published_ns = stamp_ns
        self.publish([markers.path_marker_ned(self.ns, positions_ned)], stamp_ns)


class FlownMarkers(MarkerPublisher):
    """The simulator's part: the body (in ``<vehicle>/base_link``) and the flown path, kept as a
    :class:`~quad_mpc.viewer.scene.Trail` of the mirror-grid states and published together
    every :data:`quad_mpc.markers.FLOWN_PERIOD` simulated seconds (the body with it: one
    latched message per publisher reaches a late viewer)."""

    def __init__(self, node: Node, arm_length: float) -> None:
        super().__init__(node)
        base_link = frames.vehicle_frames(node.get_namespace())[1]
        self.body = markers.body_markers(base_link, arm_length)
        self.trail = Trail(max_points=markers.FLOWN_MAX_POINTS)
        self.period_ns = round(markers.FLOWN_PERIOD * 1e9)
        self.published_ns: int | None = None
        self.publish(self.body, 0)

    def add(self, x: Sequence[float], stamp_ns: int) -> None:
        """A state (12,) NED on the mirror grid; publishes once FLOWN_PERIOD has passed."""
        self.trail.append(frames.ned_to_enu(np.asarray(x)[0:3]))
        if self.published_ns is None or stamp_ns - self.published_ns >= self.period_ns:
            self.published_ns = stamp_ns
            self.publish([*self.body, markers.path_marker(markers.NS_FLOWN,
                                                          self.trail.points())], stamp_ns)


__all__ = ["FlownMarkers", "MarkerPublisher", "NS_PREDICTED", "NS_REFERENCE", "PREDICTED_PERIOD",
           "PathMarkers"]
