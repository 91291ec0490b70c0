"""Bag -> :class:`~quad_mpc.rundata.RunData`: read the topics of a recorded run (ROS-free).

:func:`extract` reads a bag with :class:`quad_mpc.bag.BagReader`:

- ``/quad/state`` (quad_msgs/msg/QuadState): stamps and states, samples with a non-finite
  position dropped, sorted by ``header.stamp``, the first of each repeated stamp kept;
- ``/quad/reference`` (quad_msgs/msg/ReferenceTrajectory): every usable revision, as a
  :class:`~quad_mpc.trajectories.SampledTrajectory` with its start and effective ROS times;
- ``/quad/control`` (quad_msgs/msg/ControlInput): inputs without the controller's final safe
  command, non-finite ones dropped, sorted and de-duplicated as the states;
- ``/quad/mpc/status`` (quad_msgs/msg/MpcStatus): the controller's report of every step, in
  recorded order;
- the run configuration (MCAP metadata record ``"run_config"``): the vehicle and the input
  bounds.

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
from quad_sim.errors import ConfigError, QuadError

__all__ = ["TOPICS", "extract"]

#: Topics read (and their required types).
TOPICS = {
    "state": ("/quad/state", "quad_msgs/msg/QuadState"),
    "reference": ("/quad/reference", "quad_msgs/msg/ReferenceTrajectory"),
    "control": ("/quad/control", "quad_msgs/msg/ControlInput"),
    "status": ("/quad/mpc/status", "quad_msgs/msg/MpcStatus"),
}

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


def _reference_revisions(messages: list[Any], warnings: list[str]) -> list[ReferenceRevision]:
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
            warnings.append(f"/quad/reference message {order} (revision "
                            f"{getattr(msg, 'revision', '?')}) unusable: {exc}")
    return revisions


def _open(bag: str | os.PathLike[str] | BagReader) -> tuple[BagReader, list[str]]:
    """The reader and its warnings, after checking the topic types and the required topics."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    warnings: list[str] = list(reader.warnings)
    if reader.truncated:
        warnings.insert(0, "bag is damaged or incomplete: analysed up to where it is readable")
    topics = reader.topics
    for topic, type_name in TOPICS.values():
        have = topics.get(topic)
        if have is not None and have != type_name:
            raise BagError(f"{reader.path}: {topic} has type {have}, expected {type_name}")
    for key in ("state", "reference"):
        topic = TOPICS[key][0]
        if reader.counts.get(topic, 0) == 0:
            listed = ", ".join(f"{t} ({n})" for t, n in sorted(reader.counts.items())) or "none"
            where = " in its readable part" if reader.truncated else ""
            raise BagError(f"{reader.path}: no {topic} messages{where} (messages per topic: "
                           f"{listed})")
    return reader, warnings


def _decode(reader: BagReader, warnings: list[str]
            ) -> tuple[dict[str, list[Any]], float]:
    """The decoded messages of every topic of :data:`TOPICS`, by key, in recorded order, and
    the span of their publish times [s] (the recorder's wall-clock reception times; its log
    times are simulated)."""
    wanted = {topic: key for key, (topic, _type) in TOPICS.items()}
    decoded: dict[str, list[Any]] = {key: [] for key in TOPICS}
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


def _states(messages: list[Any], path: Any, warnings: list[str]
            ) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (n,) [ns] and states (n, 12) of usable /quad/state samples, sorted, unique."""
    t_ns = np.array([_stamp_ns(m.header.stamp) for m in messages], dtype=np.int64)
    states = np.array([[m.position.x, m.position.y, m.position.z,
                        m.velocity.x, m.velocity.y, m.velocity.z,
                        m.euler.x, m.euler.y, m.euler.z,
                        m.body_rates.x, m.body_rates.y, m.body_rates.z] for m in messages],
                      dtype=float).reshape(-1, 12)
    finite = np.all(np.isfinite(states[:, 0:3]), axis=1)
    if not np.all(finite):
        warnings.append(f"/quad/state: {int(np.count_nonzero(~finite))} sample(s) with a "
                        "non-finite position ignored")
        t_ns, states = t_ns[finite], states[finite]
    if t_ns.size == 0:
        raise BagError(f"{path}: no usable /quad/state samples")
    idx = _sorted_unique(t_ns, "/quad/state", warnings)
    return t_ns[idx], states[idx]


def _controls(messages: list[Any], warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Times (k,) [s] and inputs (k, 4) of the finite inputs, sorted, unique."""
    if not messages:
        return np.zeros(0), np.zeros((0, 4))
    c_ns = np.array([_stamp_ns(m.header.stamp) for m in messages], dtype=np.int64)
    c_u = np.array([[m.u1, m.u2, m.u3, m.u4] for m in messages], dtype=float)
    ok = np.all(np.isfinite(c_u), axis=1)
    if not np.all(ok):
        warnings.append(f"/quad/control: {int(np.count_nonzero(~ok))} non-finite input(s) "
                        "ignored")
        c_ns, c_u = c_ns[ok], c_u[ok]
    if c_ns.size == 0:
        return np.zeros(0), np.zeros((0, 4))
    order = _sorted_unique(c_ns, "/quad/control", warnings)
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


def extract(bag: str | os.PathLike[str] | BagReader) -> RunData:
    """The data of one recorded run.

    Parameters
    ----------
    bag : str, Path or BagReader
        Bag directory or .mcap file (or an open reader).

    Returns
    -------
    RunData
        ``wall_time`` is the publish-time span of the bag (the recorder's wall-clock
        reception times); ``warnings`` lists its damage and the
        data dropped.

    Raises
    ------
    BagError
        The bag cannot be read, or has no usable /quad/state or /quad/reference messages (a
        damaged bag is read up to where it is readable; ``source.truncated`` says so).
    """
    reader, warnings = _open(bag)
    decoded, wall_time = _decode(reader, warnings)
    config = reader.metadata.get("run_config", {})
    t_ns, states = _states(decoded["state"], reader.path, warnings)
    revisions = _reference_revisions(decoded["reference"], warnings)
    if not revisions:
        raise BagError(f"{reader.path}: no usable /quad/reference message")
    vehicle = _vehicle(config, warnings)
    lower, upper, bounds_source = _input_bounds(config, vehicle, warnings)
    # The controller's final safe command on shutdown is not part of the run: it answers no
    # measurement.
    controls = [m for m in decoded["control"] if m.header.frame_id != SAFE_STOP_FRAME]
    control_t, control_u = _controls(controls, warnings)
    return RunData(
        t_ns=t_ns, states=states, control_t=control_t, controls=control_u,
        status=_status_log(decoded["status"]), references=revisions, vehicle=vehicle,
        lower=np.asarray(lower, float), upper=np.asarray(upper, float),
        bounds_source=bounds_source, config=config, warnings=warnings,
        wall_time=wall_time,
        source=RunSource(path=str(reader.path), truncated=bool(reader.truncated),
                         counts=dict(sorted(reader.counts.items())), library=reader.library),
        reference_messages=len(decoded["reference"]), control_messages=len(controls))
