"""The topic table of the quad_mpc graph: the one place for topic names and message types.

ROS-free, because the offline tools (``analyze``, the bag reader) need the same names as the
nodes. Names are the defaults of the default vehicle namespace ``/quad``; ``/clock`` is global.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes
    ----------
    name : str
        Fully qualified default name, e.g. ``"/quad/state"``.
    type : str
        rosbag2 type name, e.g. ``"quad_msgs/msg/QuadState"``.
    latched : bool
        Published TRANSIENT_LOCAL (late joiners get the last message).
    """

    name: str
    type: str
    latched: bool = False


GRAPH: dict[str, Topic] = {
    "state": Topic("/quad/state", "quad_msgs/msg/QuadState"),
    "measurement": Topic("/quad/measurement", "quad_msgs/msg/Measurement"),
    "odom": Topic("/quad/odom", "nav_msgs/msg/Odometry"),
    "control": Topic("/quad/control", "quad_msgs/msg/ControlInput"),
    "reference": Topic("/quad/reference", "quad_msgs/msg/ReferenceTrajectory", latched=True),
    "reference_path": Topic("/quad/reference_path", "nav_msgs/msg/Path", latched=True),
    "setpoint": Topic("/quad/setpoint", "geometry_msgs/msg/PoseStamped"),
    "status": Topic("/quad/mpc/status", "quad_msgs/msg/MpcStatus"),
    "predicted_path": Topic("/quad/mpc/predicted_path", "nav_msgs/msg/Path"),
    "clock": Topic("/clock", "rosgraph_msgs/msg/Clock"),
    # The start handshake (JSON in std_msgs/String, latched): the simulator's run
    # configuration, and the controller's confirmation of it.
    "run_config": Topic("/quad/run_config", "std_msgs/msg/String", latched=True),
    "controller": Topic("/quad/controller_ready", "std_msgs/msg/String", latched=True),
}
"""Every topic of the graph, by role."""

TOPICS: dict[str, str] = {key: topic.name for key, topic in GRAPH.items()}
"""Role -> default topic name."""

TOPIC_TYPES: dict[str, str] = {topic.name: topic.type for topic in GRAPH.values()}
"""Default topic name -> rosbag2 type name."""

LATCHED_TOPICS: frozenset[str] = frozenset(t.name for t in GRAPH.values() if t.latched)
"""Default names of the latched (TRANSIENT_LOCAL) topics."""
