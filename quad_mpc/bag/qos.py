"""``offered_qos_profiles`` as rosbag2 (Jazzy) records them in MCAP channels and metadata.yaml."""

from __future__ import annotations

import copy
import functools
from typing import Any

import yaml

from quad_sim.errors import ConfigError

__all__ = ["parse_qos_yaml", "qos_profile_yaml"]

# rmw's RMW_DURATION_INFINITE as rosbag2 (Jazzy) records it for "no deadline/lifespan/lease".
_RMW_INFINITE = {"sec": 9223372036, "nsec": 854775807}


@functools.lru_cache(maxsize=64)
def qos_profile_yaml(reliability: str = "reliable", durability: str = "volatile",
                     history: str = "keep_last", depth: int = 10) -> str:
    """An ``offered_qos_profiles`` string as rosbag2 (Jazzy) records it for one publisher.

    Parameters
    ----------
    reliability : {"reliable", "best_effort"}
    durability : {"volatile", "transient_local"}
    history : {"keep_last", "keep_all"}
    depth : int
        History depth (>= 0).

    Returns
    -------
    str
        YAML list with one QoS mapping (deadline, lifespan and liveliness lease infinite).
        Several publishers' strings concatenated are their list (what rosbag2 records).

    Notes
    -----
    Cached: the recorder registers a topic inside the callback of its first message, and
    (pure-Python) YAML costs ~1-2 ms of CPU per call. Four YAML calls per topic, for the ~10
    topics whose first messages all come at a run's start, made a recorder starved of CPU
    (2 CPU hogs, load 15-20) take one message per ~0.1 s for the first half second: a SIGKILL
    then lost up to 0.6 s of messages (docs/reliability.md).
    """
    allowed = {"reliability": ("reliable", "best_effort", "system_default"),
               "durability": ("volatile", "transient_local", "system_default"),
               "history": ("keep_last", "keep_all", "system_default")}
    for name, value in (("reliability", reliability), ("durability", durability),
                        ("history", history)):
        if value not in allowed[name]:
            raise ConfigError(f"QoS {name} {value!r} is not one of {allowed[name]}")
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
        raise ConfigError(f"QoS depth must be an integer >= 0, got {depth!r}")
    profile = {
        "history": history, "depth": depth, "reliability": reliability,
        "durability": durability, "deadline": dict(_RMW_INFINITE),
        "lifespan": dict(_RMW_INFINITE), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_RMW_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False, default_flow_style=False)


def parse_qos_yaml(topic: str, qos_yaml: str) -> list[Any]:
    """The profiles of an ``offered_qos_profiles`` string (``""`` -> ``[]``).

    Raises
    ------
    ConfigError
        Not YAML, or not a list of mappings.
    """
    return copy.deepcopy(_load_qos_yaml(topic, qos_yaml))


@functools.lru_cache(maxsize=64)
def _load_qos_yaml(topic: str, qos_yaml: str) -> list[Any]:
    """:func:`parse_qos_yaml`, cached (see :func:`qos_profile_yaml`'s notes)."""
    if not qos_yaml:
        return []
    try:
        value = yaml.safe_load(qos_yaml)
    except yaml.YAMLError as exc:
        raise ConfigError(f"offered_qos_profiles of {topic} is not valid YAML: {exc}") from exc
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise ConfigError(f"offered_qos_profiles of {topic} must be a YAML list of QoS "
                          f"mappings (see qos_profile_yaml), got {type(value).__name__}")
    return value
