"""Bag -> :class:`~quad_mpc.rundata.RunData`: read the topics of a recorded run (ROS-free).

:func:`extract` reads one vehicle of a bag with :class:`quad_mpc.bag.BagReader`; the names are
the topic table's (:mod:`quad_mpc.topics`) in the vehicle's namespace (default ``/quad``; a
fleet bag holds one namespace per vehicle, :func:`bag_vehicles` lists them):

- ``/quad/state`` (quad_msgs/msg/QuadState): stamps and states, samples with a non-finite
  position dropped, sorted by ``header.stamp``, the first of each repeated stamp kept;
- ``/quad/reference`` (quad_msgs/msg/ReferenceTrajectory): every usable revision, as a
  :class:`~quad_mpc.trajectories.SampledTrajectory` with its start and effective ROS times;
- ``/quad/control`` (quad_msgs/msg/ControlInput): inputs without the controller's final safe
  command, non-finite ones dropped, sorted and de-duplicated as the states;
- ``/quad/mpc/status`` (quad_msgs/msg/MpcStatus): the controller's report of every step, in
  recorded order;
- the run configuration (MCAP metadata record ``"run_config"``): the vehicle and the input
  bounds (a fleet's: the vehicle's entry of its ``fleet`` key over the shared keys).

Damage and unusable data become warnings; what the analysis cannot do without raises.
Messages are decoded by :mod:`quad_mpc.bag` (mcap_ros2's pure-Python decoder, no rclpy), so
their fields are read here rather than by :mod:`quad_mpc.conversions`, which needs rclpy's
message classes.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from quad_mpc.bag import BagReader
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.rundata import ReferenceRevision, RunData, RunSource, StatusLog
from quad_mpc.bag.errors import BagError
from quad_mpc.topics import GRAPH, NAMESPACE, namespace as vehicle_namespace, role_of, vehicles
from quad_sim.errors import ConfigError, QuadError

__all__ = ["TOPICS", "bag_vehicles", "extract", "topics"]

#: The roles read.
ROLES = ("state", "reference", "control", "status")


def topics(namespace: str = NAMESPACE) -> dict[str, tuple[str, str]]:
    """Role -> (topic, required type) of the topics read, in the vehicle ``namespace``."""
    return {key: (GRAPH[key].resolve(namespace), GRAPH[key].type) for key in ROLES}


#: Topics read (and their required types) in the default namespace.
TOPICS = topics()

_NS = 1_000_000_000


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def _sorted_unique(t_ns: np.ndarray, what: str, warnings: list[str]) -> np.ndarray:
    """Indices that sort by stamp and keep the first sample of each repeated stamp."""
    order = np.argsort(t_ns, kind="stable")
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(t_ns[order]) > 0
    dropped = int(order.size - np.count_nonzero(keep))
    if dropped:
        warnings.append(f"{what}: {dropped} message(s) with a repeated header.stamp ignored")
    return order[keep]


def _json_list(config: dict[str, str], key: str, warnings: list[str]) -> np.ndarray | None:
    if key not in config:
        return None
    try:
        value = np.asarray(json.loads(config[key]), dtype=float)
        if value.shape != (4,) or np.any(np.isnan(value)):
            raise ValueError(f"shape {value.shape}")
        return value
    except (ValueError, TypeError) as exc:
        warnings.append(f"run_config[{key!r}] is not a JSON list of 4 numbers ({exc}); "
                        "ignored")
        return None


def _vehicle(config: dict[str, str], warnings: list[str]) -> Any:
    from quad_sim.params import VehicleParams

    if "vehicle" in config:
        try:
            return VehicleParams.from_mapping(json.loads(config["vehicle"]))
        except (ValueError, TypeError, QuadError) as exc:
            warnings.append(f"run_config['vehicle'] unusable ({exc}); using the paper's "
                            "vehicle")
    return VehicleParams()


def _input_bounds(config: dict[str, str], vehicle: Any, warnings: list[str]
                  ) -> tuple[np.ndarray, np.ndarray, str]:
    """Input bounds (4,), (4,) of the run and their source (run_config, vehicle or paper)."""
    lower, upper = vehicle.input_bounds()
    source = "vehicle" if "vehicle" in config else "paper"
    cfg_lower = _json_list(config, "input_bounds_lower", warnings)
    cfg_upper = _json_list(config, "input_bounds_upper", warnings)
    if cfg_lower is not None and cfg_upper is not None:
        if np.all(cfg_lower < cfg_upper):
            lower, upper, source = cfg_lower, cfg_upper, "run_config"
        else:
            warnings.append("run_config input bounds have lower >= upper; ignored")
    elif (cfg_lower is None) != (cfg_upper is None):
        warnings.append("run_config has only one of input_bounds_lower/upper; ignored")
    return lower, upper, source


def _reference_revisions(messages: list[Any], warnings: list[str], topic: str
                         ) -> list[ReferenceRevision]:
    from quad_mpc.trajectories import SampledTrajectory

    revisions = []
    for order, msg in enumerate(messages):
        try:
            n = len(msg.x)
            if n == 0 or len(msg.y) != n or len(msg.z) != n or len(msg.yaw) != n:
                raise ConfigError(f"arrays x/y/z/yaw of lengths {len(msg.x)}/{len(msg.y)}/"
                                  f"{len(msg.z)}/{len(msg.yaw)}")
            positions = np.column_stack([np.asarray(msg.x, float), np.asarray(msg.y, float),
                                         np.asarray(msg.z, float)])
            nv = (len(msg.vx), len(msg.vy), len(msg.vz))
            velocities = None
            if nv != (0, 0, 0):
                if nv != (n, n, n):
                    raise ConfigError(f"velocity arrays of lengths {nv}, expected 0 or {n}")
                velocities = np.column_stack([np.asarray(msg.vx, float),
                                              np.asarray(msg.vy, float),
                                              np.asarray(msg.vz, float)])
            effective = float(msg.effective_time)
            if not math.isfinite(effective):
                raise ConfigError(f"effective_time {effective}")
            trajectory = SampledTrajectory(float(msg.t0), float(msg.dt), positions,
                                           np.asarray(msg.yaw, float), velocities,
                                           name=str(msg.name) or "reference")
            start_ns = _stamp_ns(msg.start_time)
            revisions.append(ReferenceRevision(int(msg.revision), order, start_ns,
                                               start_ns + int(round(effective * 1e9)),
                                               str(msg.name), trajectory))
        except (QuadError, ValueError, TypeError, OverflowError) as exc:
            warnings.append(f"{topic} message {order} (revision "
                            f"{getattr(msg, 'revision', '?')}) unusable: {exc}")
    return revisions


def bag_vehicles(bag: str | os.PathLike[str] | BagReader) -> list[str]:
    """The vehicle namespaces of a bag (those with a ``state`` topic), sorted."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    return vehicles(reader.topics)


def _pick(reader: BagReader, namespace: str | None) -> str:
    """The vehicle namespace to read: ``namespace`` (``uav2`` or ``/uav2``), else the bag's
    only vehicle (the default namespace when the bag has none)."""
    found = vehicles(reader.topics)
    if namespace is not None:
        ns = namespace if namespace == NAMESPACE else _normalized(namespace)
        if found and ns not in found:
            raise ConfigError(f"{reader.path}: no vehicle {ns} in the bag (its vehicles: "
                              f"{', '.join(found)})")
        return ns
    if len(found) > 1:
        raise ConfigError(f"{reader.path}: the bag holds {len(found)} vehicles "
                          f"({', '.join(found)}); choose one (analyze --namespace NAME)")
    return found[0] if found else NAMESPACE


def _normalized(namespace: str) -> str:
    """``/uav2`` of ``uav2``; a nested namespace (``/team/uav2``) is taken as given."""
    text = "/" + str(namespace).strip("/")
    if text.count("/") > 1:
        return text
    try:
        return vehicle_namespace(text)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _open(bag: str | os.PathLike[str] | BagReader, namespace: str | None = None
          ) -> tuple[BagReader, list[str], dict[str, tuple[str, str]]]:
    """The reader, its warnings and the vehicle's topics, after checking the topic types and
    the required topics."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    warnings: list[str] = list(reader.warnings)
    if reader.truncated:
        warnings.insert(0, "bag is damaged or incomplete: analysed up to where it is readable")
    wanted = topics(_pick(reader, namespace))
    have_types = reader.topics
    for topic, type_name in wanted.values():
        have = have_types.get(topic)
        if have is not None and have != type_name:
            raise BagError(f"{reader.path}: {topic} has type {have}, expected {type_name}")
    for key in ("state", "reference"):
        topic = wanted[key][0]
        if reader.counts.get(topic, 0) == 0:
            listed = ", ".join(f"{t} ({n})" for t, n in sorted(reader.counts.items())) or "none"
            where = " in its readable part" if reader.truncated else ""
            raise BagError(f"{reader.path}: no {topic} messages{where} (messages per topic: "
                           f"{listed})")
    return reader, warnings, wanted


def _decode(reader: BagReader, names: dict[str, tuple[str, str]], warnings: list[str]
            ) -> tuple[dict[str, list[Any]], float]:
    """The decoded messages of every topic of ``names`` (:func:`topics`), by key, in recorded
    order, and the span of their publish times [s] (the recorder's wall-clock reception
    times; its log times are simulated)."""
    wanted = {topic: key for key, (topic, _type) in names.items()}
    decoded: dict[str, list[Any]] = {key: [] for key in names}
    undecodable: dict[str, int] = {}
    first = last = None
    for message in reader.messages(list(wanted)):
        wall = message.publish_time_ns
        first = wall if first is None else min(first, wall)
        last = wall if last is None else max(last, wall)
        try:
            decoded[wanted[message.topic]].append(message.decoded)
        except BagError:
            undecodable[message.topic] = undecodable.get(message.topic, 0) + 1
    for topic, n in undecodable.items():
        warnings.append(f"{topic}: {n} message(s) could not be decoded and were skipped")
    return decoded, (last - first) * 1e-9 if first is not None else 0.0


def _states(messages: list[Any], path: Any, warnings: list[str], topic: str = TOPICS[
        "state"][0]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (n,) [ns] and states (n, 12) of usable ``topic`` samples, sorted, unique."""
    t_ns = np.array([_stamp_ns(m.header.stamp) for m in messages], dtype=np.int64)
    states = np.array([[m.position.x, m.position.y, m.position.z,
                        m.velocity.x, m.velocity.y, m.velocity.z,
                        m.euler.x, m.euler.y, m.euler.z,
                        m.body_rates.x, m.body_rates.y, m.body_rates.z] for m in messages],
                      dtype=float).reshape(-1, 12)
    finite = np.all(np.isfinite(states[:, 0:3]), axis=1)
    if not np.all(finite):
        warnings.append(f"{topic}: {int(np.count_nonzero(~finite))} sample(s) with a "
                        "non-finite position ignored")
        t_ns, states = t_ns[finite], states[finite]
    if t_ns.size == 0:
        raise BagError(f"{path}: no usable {topic} samples")
    idx = _sorted_unique(t_ns, topic, warnings)
    return t_ns[idx], states[idx]


def _controls(messages: list[Any], warnings: list[str], topic: str = TOPICS["control"][0]
              ) -> tuple[np.ndarray, np.ndarray]:
    """Times (k,) [s] and inputs (k, 4) of the finite inputs, sorted, unique."""
    if not messages:
        return np.zeros(0), np.zeros((0, 4))
    c_ns = np.array([_stamp_ns(m.header.stamp) for m in messages], dtype=np.int64)
    c_u = np.array([[m.u1, m.u2, m.u3, m.u4] for m in messages], dtype=float)
    ok = np.all(np.isfinite(c_u), axis=1)
    if not np.all(ok):
        warnings.append(f"{topic}: {int(np.count_nonzero(~ok))} non-finite input(s) "
                        "ignored")
        c_ns, c_u = c_ns[ok], c_u[ok]
    if c_ns.size == 0:
        return np.zeros(0), np.zeros((0, 4))
    order = _sorted_unique(c_ns, topic, warnings)
    return c_ns[order] * 1e-9, c_u[order]


def _status_log(messages: list[Any]) -> StatusLog | None:
    if not messages:
        return None
    last = messages[-1]
    return StatusLog(
        t=np.array([_stamp_ns(m.header.stamp) for m in messages], dtype=np.int64) * 1e-9,
        solver_status=[str(m.solver_status) or "none" for m in messages],
        solve_time=np.array([float(m.solve_time) for m in messages], dtype=float),
        fallback=np.array([bool(m.fallback) for m in messages], dtype=bool),
        mode=np.array([int(m.mode) for m in messages], dtype=int),
        clipped=np.array([bool(m.clipped) for m in messages], dtype=bool),
        step_time=np.array([float(m.step_time) for m in messages], dtype=float),
        iterations=np.array([int(m.iterations) for m in messages], dtype=np.int64),
        totals={"solver_failures": int(last.solver_failures_total),
                "fallbacks": int(last.fallbacks_total),
                "rejected_inputs": int(last.rejected_inputs_total)})


def _counts(reader: BagReader, ns: str) -> dict[str, int]:
    """Messages per topic of the vehicle ``ns`` and of the topics of no other vehicle."""
    others = set(vehicles(reader.topics)) - {ns}
    return {t: n for t, n in sorted(reader.counts.items())
            if (role_of(t) or ("", ""))[0] not in others}


def vehicle_config(config: dict[str, str], namespace: str, warnings: list[str]
                   ) -> dict[str, str]:
    """The run configuration of one vehicle: a fleet bag's ``run_config`` has a ``fleet`` key
    (JSON: namespace -> that vehicle's keys, e.g. ``vehicle``, ``input_bounds_lower``,
    ``mpc_node``), laid over the shared keys; a single vehicle's is returned as it is."""
    if "fleet" not in config:
        return config
    shared = {k: v for k, v in config.items() if k != "fleet"}
    try:
        fleet = json.loads(config["fleet"])
        entry = fleet[namespace]
        if not isinstance(entry, dict):
            raise TypeError(f"entry of type {type(entry).__name__}")
    except (ValueError, KeyError, TypeError) as exc:
        warnings.append(f"run_config['fleet'] has no usable entry for {namespace} ({exc}); "
                        "using the shared configuration")
        return shared
    return {**shared, **{str(k): json.dumps(v) for k, v in entry.items()},
            "namespace": json.dumps(namespace)}


def extract(bag: str | os.PathLike[str] | BagReader, namespace: str | None = None) -> RunData:
    """The data of one recorded run (one vehicle of a fleet bag).

    Parameters
    ----------
    bag : str, Path or BagReader
        Bag directory or .mcap file (or an open reader).
    namespace : str, optional
        The vehicle (``uav2`` or ``/uav2``); default: the bag's only vehicle (``/quad`` in a
        single-vehicle run).

    Returns
    -------
    RunData
        ``wall_time`` is the publish-time span of the vehicle's messages (the recorder's
        wall-clock reception times); ``warnings`` lists its damage and the data dropped;
        ``source.namespace`` is the vehicle's namespace.

    Raises
    ------
    BagError
        The bag cannot be read, or has no usable state or reference messages of the vehicle (a
        damaged bag is read up to where it is readable; ``source.truncated`` says so).
    ConfigError
        ``namespace`` is no vehicle of the bag, or none was given and the bag has several.
    """
    reader, warnings, names = _open(bag, namespace)
    ns = names["state"][0].rsplit("/", 1)[0] or "/"
    decoded, wall_time = _decode(reader, names, warnings)
    config = vehicle_config(reader.metadata.get("run_config", {}), ns, warnings)
    t_ns, states = _states(decoded["state"], reader.path, warnings, names["state"][0])
    revisions = _reference_revisions(decoded["reference"], warnings, names["reference"][0])
    if not revisions:
        raise BagError(f"{reader.path}: no usable {names['reference'][0]} message")
    vehicle = _vehicle(config, warnings)
    lower, upper, bounds_source = _input_bounds(config, vehicle, warnings)
    # The controller's final safe command on shutdown is not part of the run: it answers no
    # measurement.
    controls = [m for m in decoded["control"] if m.header.frame_id != SAFE_STOP_FRAME]
    control_t, control_u = _controls(controls, warnings, names["control"][0])
    return RunData(
        t_ns=t_ns, states=states, control_t=control_t, controls=control_u,
        status=_status_log(decoded["status"]), references=revisions, vehicle=vehicle,
        lower=np.asarray(lower, float), upper=np.asarray(upper, float),
        bounds_source=bounds_source, config=config, warnings=warnings,
        wall_time=wall_time,
        source=RunSource(path=str(reader.path), truncated=bool(reader.truncated),
                         counts=_counts(reader, ns), library=reader.library, namespace=ns),
        reference_messages=len(decoded["reference"]), control_messages=len(controls))
