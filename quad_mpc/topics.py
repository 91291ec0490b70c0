"""The topic table of the quad_mpc graph: the one place for topic names and message types.

ROS-free, because the offline tools (``analyze``, ``replay``, the bag reader) need the same
names as the nodes.

Names follow the ROS conventions: every vehicle topic is relative to the node's namespace
(``state``, ``mpc/status``, ...), so ``-r __ns:=/uav2`` moves all of a node's topics to
``/uav2/...``; the nodes' default namespace is :data:`NAMESPACE` (``/quad``), which gives the
names of a single-vehicle run (``/quad/state``, ...). ``/clock`` is global: one simulated clock
for every vehicle of a graph.

- :data:`NAMES`: role -> the name the nodes create their publishers and subscriptions with
  (relative, resolved by ROS with the node's namespace and remappings; ``/clock`` absolute);
- :data:`TOPICS`: role -> fully qualified name in the default namespace (``/quad/state``), what
  tools and tests that are not nodes in that namespace use; :func:`topics_in` gives them for any
  vehicle namespace;
- :func:`role_of`, :func:`type_of`, :func:`vehicles`: a recorded name back to its vehicle and
  role (the recorder, ``analyze`` and ``replay`` find every vehicle of a bag with them).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable

#: Default namespace of a vehicle's nodes and topics.
NAMESPACE = "/quad"

#: A vehicle name (one ROS name token: the namespace ``/<name>``). One token, so that no
#: vehicle's namespace can hold another's topics (``/uav`` and ``/uav/mpc`` would both own
#: ``/uav/mpc/status``).
VEHICLE_NAME = r"[A-Za-z][A-Za-z0-9_]*"


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes
    ----------
    name : str
        Name relative to the vehicle namespace, e.g. ``"mpc/status"``, or absolute for a
        global topic (``"/clock"``).
    type : str
        rosbag2 type name, e.g. ``"quad_msgs/msg/QuadState"``.
    latched : bool
        Published TRANSIENT_LOCAL (late joiners get the last message).
    """

    name: str
    type: str
    latched: bool = False

    @property
    def is_global(self) -> bool:
        """The same topic for every vehicle (absolute name)."""
        return self.name.startswith("/")

    def resolve(self, namespace: str = NAMESPACE) -> str:
        """The fully qualified name in ``namespace`` (a global topic's own name)."""
        if self.is_global:
            return self.name
        return f"{namespace.rstrip('/')}/{self.name}"


GRAPH: dict[str, Topic] = {
    "state": Topic("state", "quad_msgs/msg/QuadState"),
    "measurement": Topic("measurement", "quad_msgs/msg/Measurement"),
    "odom": Topic("odom", "nav_msgs/msg/Odometry"),
    "control": Topic("control", "quad_msgs/msg/ControlInput"),
    "reference": Topic("reference", "quad_msgs/msg/ReferenceTrajectory", latched=True),
    "reference_path": Topic("reference_path", "nav_msgs/msg/Path", latched=True),
    "setpoint": Topic("setpoint", "geometry_msgs/msg/PoseStamped"),
    "status": Topic("mpc/status", "quad_msgs/msg/MpcStatus"),
    "predicted_path": Topic("mpc/predicted_path", "nav_msgs/msg/Path"),
    # visualization_msgs markers of the vehicle (quad_mpc.markers): body, flown, reference and
    # predicted paths, each publisher's last message kept for late viewers.
    "markers": Topic("markers", "visualization_msgs/msg/MarkerArray", latched=True),
    "clock": Topic("/clock", "rosgraph_msgs/msg/Clock"),
    # REP 105 transforms, one tree per vehicle under its own frame prefix (quad_mpc.frames).
    "tf": Topic("/tf", "tf2_msgs/msg/TFMessage"),
    "tf_static": Topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True),
    # Every node's health, diagnostic_updater style (quad_mpc.diagnostics).
    "diagnostics": Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    # The start handshake (JSON in std_msgs/String, latched): the simulator's run
    # configuration, and the controller's confirmation of it. Per vehicle, like the data.
    "run_config": Topic("run_config", "std_msgs/msg/String", latched=True),
    "controller": Topic("controller_ready", "std_msgs/msg/String", latched=True),
}
"""Every topic of the graph, by role."""

NAMES: dict[str, str] = {key: topic.name for key, topic in GRAPH.items()}
"""Role -> the name a node uses (relative to its namespace; ``/clock`` absolute)."""


def namespace(vehicle: str) -> str:
    """The namespace ``/<vehicle>`` of a vehicle name (``"uav1"`` or ``"/uav1"``).

    Raises
    ------
    ValueError
        Not one ROS name token (letters, digits, underscores, starting with a letter, no
        ``__``).
    """
    name = str(vehicle).strip("/") if isinstance(vehicle, str) else vehicle
    if not isinstance(name, str) or not re.fullmatch(VEHICLE_NAME, name) or "__" in name:
        raise ValueError(f"vehicle name {vehicle!r} is not one ROS name token (letters, digits "
                         "and single underscores, starting with a letter, e.g. uav1)")
    return f"/{name}"


def topics_in(ns: str = NAMESPACE) -> dict[str, str]:
    """Role -> fully qualified topic name in the vehicle namespace ``ns`` (e.g. ``/uav2``)."""
    return {key: topic.resolve(ns) for key, topic in GRAPH.items()}


TOPICS: dict[str, str] = topics_in(NAMESPACE)
"""Role -> fully qualified name in the default namespace (``/quad/state``, ..., ``/clock``)."""

TOPIC_TYPES: dict[str, str] = {TOPICS[key]: topic.type for key, topic in GRAPH.items()}
"""Default topic name -> rosbag2 type name."""

LATCHED_TOPICS: frozenset[str] = frozenset(TOPICS[k] for k, t in GRAPH.items() if t.latched)
"""Default names of the latched (TRANSIENT_LOCAL) topics."""

# Longest relative names first: "mpc/status" must win over any shorter suffix.
_BY_SUFFIX = sorted(((t.name, key) for key, t in GRAPH.items() if not t.is_global),
                    key=lambda item: -len(item[0]))


def role_of(name: str) -> tuple[str, str] | None:
    """(vehicle namespace, role) of a fully qualified topic name, or None if it is none of the
    table's. The namespace of a global topic is ``""``; a vehicle topic at the root has
    ``"/"``.

    >>> role_of("/uav2/mpc/status")
    ('/uav2', 'status')
    """
    for key, topic in GRAPH.items():
        if topic.is_global and name == topic.name:
            return "", key
    for rel, key in _BY_SUFFIX:
        if name.endswith("/" + rel):
            ns = name[: -len(rel) - 1]
            if ns == "" or ns.startswith("/"):
                return ns or "/", key
    return None


def type_of(name: str) -> str | None:
    """The table's message type of a fully qualified topic name in any namespace."""
    found = role_of(name)
    return GRAPH[found[1]].type if found else None


def is_latched(name: str) -> bool:
    """True for the table's latched topics, in any namespace."""
    found = role_of(name)
    return bool(found) and GRAPH[found[1]].latched


def vehicles(names: Iterable[str]) -> list[str]:
    """The vehicle namespaces among topic ``names``: those with a ``state`` topic, sorted."""
    found = {role_of(n) for n in names}
    return sorted(ns for ns, key in (f for f in found if f) if key == "state")
