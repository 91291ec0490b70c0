"""A vehicle's TF tree on ``/tf`` and ``/tf_static`` (REP 105, REP 103).

``map`` -> ``<vehicle>/odom`` (static, identity) -> ``<vehicle>/base_link`` (the true state, ENU
world and FLU body, as the ``/quad/odom`` mirror), the frame prefix being the vehicle's
namespace (:func:`quad_mpc.frames.vehicle_frames`): each vehicle of a fleet publishes its own tree
under the common ``map``, which is how RViz, Foxglove and tf2 listeners place it.
"""

from __future__ import annotations

from typing import Sequence

from rclpy.node import Node
from rclpy.publisher import Publisher
from tf2_msgs.msg import TFMessage

from quad_mpc import frames
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import NAMES


class TfBroadcaster:
    """Publishes one vehicle's transforms for ``node`` (its namespace names the vehicle).

    The static transform is published (latched) once, at construction; :meth:`publish` sends
    the body transform of one state as CDR bytes (the simulator calls it on the mirror grid,
    after the measurement that the controller waits for has gone out).

    Examples
    --------
    >>> tf = TfBroadcaster(node)                       # doctest: +SKIP
    >>> tf.publish(x, t_ns)                            # doctest: +SKIP
    """

    def __init__(self, node: Node) -> None:
        self.odom, self.base_link = frames.vehicle_frames(node.get_namespace())
        self.pub = node.create_publisher(TFMessage, NAMES["tf"], DATA)
        self.pub_static = node.create_publisher(TFMessage, NAMES["tf_static"], LATCHED)
        self.pub_static.publish(cv.static_transforms(self.odom))

    @property
    def publishers(self) -> tuple[Publisher, Publisher]:
        """The /tf and /tf_static publishers (for the end-of-run acknowledgement wait)."""
        return self.pub, self.pub_static

    def publish(self, x: Sequence[float], stamp_ns: int) -> None:
        """``<vehicle>/odom`` -> ``<vehicle>/base_link`` of the NED/FRD state ``x`` (12,) at
        ``stamp_ns`` [ns]."""
        self.pub.publish(cv.body_transform_to_cdr(x, stamp_ns, self.odom, self.base_link))
