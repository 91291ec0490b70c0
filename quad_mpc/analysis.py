"""Offline analysis of a recorded run (ROS-free): tracking, step response, controls, solver.

:func:`compute` reads a bag with :class:`quad_mpc.bag.BagReader` and evaluates, with the
functions of :mod:`quad_mpc.metrics`:

- tracking of ``/quad/state`` (quad_msgs/msg/QuadState) against ``/quad/reference``
  (quad_msgs/msg/ReferenceTrajectory). The error is taken at every state sample (the fine
  grid), with the reference evaluated at that sample's ``header.stamp`` by
  :class:`quad_mpc.trajectories.SampledTrajectory` (linear interpolation, hold after the end)
  -- the same evaluation as the in-process path, so both give identical numbers;
- step metrics (settling time, overshoot, ...) of every axis whose reference is constant over
  the evaluated samples and differs from the starting position by at least
  :data:`STEP_MIN` m;
- control effort and constraint usage of ``/quad/control`` (quad_msgs/msg/ControlInput);
- solver statistics of ``/quad/mpc/status`` (quad_msgs/msg/MpcStatus);
- run durations and the run configuration (MCAP metadata record ``"run_config"``).

Times. All times are seconds of the ``header.stamp`` time base (simulation time when the run
uses ``/clock``). Trajectory time of a reference revision is
``tau = (stamp_ns - start_time_ns) * 1e-9`` (integer nanoseconds subtracted first). The revision
applied at stamp t is the one with the highest ``revision`` (ties: the later message) among
those whose effective ROS time ``start_time + effective_time`` is <= t; state samples before
any revision is effective have no reference and are not evaluated.

Every key of :meth:`AnalysisResult.to_json` is documented in docs/bags.md.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quad_mpc import metrics
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.bag import BagError, BagReader
from quad_sim.errors import ConfigError, QuadError

__all__ = ["AnalysisResult", "compute", "format_report", "reference_at", "JSON_SCHEMA",
           "STEP_MIN", "TOPICS"]

#: Identifies the layout of :meth:`AnalysisResult.to_json` (bumped on incompatible changes).
JSON_SCHEMA = "quad_mpc.analysis/1"

#: Topics read (and their required types).
TOPICS = {
    "state": ("/quad/state", "quad_msgs/msg/QuadState"),
    "reference": ("/quad/reference", "quad_msgs/msg/ReferenceTrajectory"),
    "control": ("/quad/control", "quad_msgs/msg/ControlInput"),
    "status": ("/quad/mpc/status", "quad_msgs/msg/MpcStatus"),
}

#: Smallest |reference - initial position| [m] for which an axis counts as a step.
STEP_MIN = 0.01

#: A reference axis whose range over the evaluated samples is at most this [m] is constant.
CONSTANT_TOL = 1e-9

#: Settling band of the step metrics, fraction of the step size (the usual 2 %).
SETTLE_BAND = 0.02

#: Names of quad_msgs/MpcStatus ``mode`` values (the MODE_* constants, lower case).
MODE_NAMES = {0: "mpc", 1: "shifted_plan", 2: "fallback_lqr", 3: "no_reference",
              4: "stale_reference", 5: "stale_state", 6: "invalid_input"}

_NS = 1_000_000_000


@dataclass
class AnalysisResult:
    """Figures of one run plus the arrays behind them (for plots).

    Attributes
    ----------
    data : dict
        The report; see :meth:`to_json`.
    t : ndarray, shape (n,)
        Stamps of the evaluated state samples [s].
    position, reference : ndarray, shape (n, 3)
        NED position and reference at those samples [m].
    control_t : ndarray, shape (k,)
        Stamps of the control inputs in the window [s] (empty without /quad/control).
    control_u : ndarray, shape (k, 4)
        u1..u4 (N, N, N, N m).
    lower, upper : ndarray, shape (4,)
        Input bounds used for the constraint figures.
    solve_times : ndarray, shape (m,)
        Solve time of every status message in the window [s].
    warnings : list of str
        Damage of the bag and data problems (also in ``data["warnings"]``).
    """

    data: dict[str, Any]
    t: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    control_t: np.ndarray
    control_u: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    solve_times: np.ndarray
    warnings: list[str] = field(default_factory=list)

    @property
    def truncated(self) -> bool:
        """True if the bag was damaged and only its readable part was analysed."""
        return bool(self.data["bag"]["truncated"])

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON-ready dict (plain floats/ints/str/None; stable keys)."""
        return json.loads(json.dumps(self.data))


# ------------------------------------------------------------------------------ helpers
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


def _window_mask(t: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    mask = np.ones(t.size, dtype=bool)
    if start is not None:
        mask &= t >= start
    if end is not None:
        mask &= t <= end
    return mask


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


def _percentiles(values: np.ndarray) -> dict[str, float] | None:
    if values.size == 0:
        return None
    return {"p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99)),
            "max": float(np.max(values)), "mean": float(np.mean(values))}


@dataclass
class _Revision:
    revision: int
    order: int
    start_ns: int
    effective_ns: int
    name: str
    trajectory: Any


def _reference_revisions(messages: list[Any], warnings: list[str]) -> list[_Revision]:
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
            revisions.append(_Revision(int(msg.revision), order, start_ns,
                                       start_ns + int(round(effective * 1e9)),
                                       str(msg.name), trajectory))
        except (QuadError, ValueError, TypeError, OverflowError) as exc:
            warnings.append(f"/quad/reference message {order} (revision "
                            f"{getattr(msg, 'revision', '?')}) unusable: {exc}")
    return revisions


def reference_at(stamps_ns: Any, trajectory: Any, start_time_ns: int = 0) -> np.ndarray:
    """Reference positions at ROS-time stamps, exactly as :func:`compute` evaluates them.

    Parameters
    ----------
    stamps_ns : array_like of int, shape (n,)
        ROS times [ns] (e.g. the ``header.stamp`` of each state).
    trajectory : Trajectory
        E.g. the :class:`~quad_mpc.trajectories.SampledTrajectory` of a reference message.
    start_time_ns : int
        ROS time of trajectory time 0 (the message's ``start_time``) [ns].

    Returns
    -------
    ndarray, shape (n, 3)
        NED positions at trajectory times ``(stamps_ns - start_time_ns) * 1e-9`` [m] (integer
        nanoseconds subtracted first). The in-process path calls this too, so that both give
        bit-identical figures.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return trajectory.sample_many((stamps - np.int64(start_time_ns)) * 1e-9).position


def _evaluate_reference(t_ns: np.ndarray, revisions: list[_Revision]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Reference position at each stamp and the index of the revision used (-1: none)."""
    active = np.full(t_ns.size, -1, dtype=np.intp)
    ranked = sorted(range(len(revisions)),
                    key=lambda i: (revisions[i].revision, revisions[i].order))
    for i in ranked:  # ascending: the highest-ranked effective revision is assigned last
        active[t_ns >= revisions[i].effective_ns] = i
    reference = np.full((t_ns.size, 3), np.nan)
    for i in np.unique(active[active >= 0]):
        sel = active == i
        reference[sel] = reference_at(t_ns[sel], revisions[i].trajectory,
                                      revisions[i].start_ns)
    return reference, active


# ------------------------------------------------------------------------------ compute
def compute(bag: str | os.PathLike[str] | BagReader, start: float | None = None,
            end: float | None = None) -> AnalysisResult:
    """Analyse one recorded run.

    Parameters
    ----------
    bag : str, Path or BagReader
        Bag directory or .mcap file (or an open reader).
    start, end : float, optional
        Evaluation window [s] in the ``header.stamp`` time base; default: everything.

    Returns
    -------
    AnalysisResult

    Raises
    ------
    BagError
        The bag cannot be read, or has no usable /quad/state or /quad/reference messages (a
        damaged bag is analysed up to where it is readable; ``truncated`` says so).
    ConfigError
        Bad window (start > end, not finite, no samples in it).
    """
    for name, value in (("start", start), ("end", end)):
        if value is not None and not (isinstance(value, (int, float))
                                      and math.isfinite(value)):
            raise ConfigError(f"--{name} must be a finite number of seconds, got {value!r}")
    if start is not None and end is not None and start > end:
        raise ConfigError(f"--start {start} s is after --end {end} s")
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

    wanted = {topic: key for key, (topic, _type) in TOPICS.items()}
    decoded: dict[str, list[Any]] = {key: [] for key in TOPICS}
    undecodable: dict[str, int] = {}
    for message in reader.messages(list(wanted)):
        try:
            decoded[wanted[message.topic]].append(message.decoded)
        except BagError:
            undecodable[message.topic] = undecodable.get(message.topic, 0) + 1
    for topic, n in undecodable.items():
        warnings.append(f"{topic}: {n} message(s) could not be decoded and were skipped")

    config = reader.metadata.get("run_config", {})

    # -- states ------------------------------------------------------------------------------
    states = decoded["state"]
    state_ns = np.array([_stamp_ns(m.header.stamp) for m in states], dtype=np.int64)
    state_pos = np.array([[m.position.x, m.position.y, m.position.z] for m in states],
                         dtype=float).reshape(-1, 3)
    finite = np.all(np.isfinite(state_pos), axis=1)
    if not np.all(finite):
        warnings.append(f"/quad/state: {int(np.count_nonzero(~finite))} sample(s) with a "
                        "non-finite position ignored")
        state_ns, state_pos = state_ns[finite], state_pos[finite]
    if state_ns.size == 0:
        raise BagError(f"{reader.path}: no usable /quad/state samples")
    idx = _sorted_unique(state_ns, "/quad/state", warnings)
    state_ns, state_pos = state_ns[idx], state_pos[idx]
    state_t = state_ns * 1e-9

    revisions = _reference_revisions(decoded["reference"], warnings)
    if not revisions:
        raise BagError(f"{reader.path}: no usable /quad/reference message")
    reference, active = _evaluate_reference(state_ns, revisions)
    has_ref = active >= 0
    if not np.any(has_ref):
        raise BagError(f"{reader.path}: no /quad/state sample lies after the first reference "
                       "revision became effective")
    in_window = _window_mask(state_t, start, end)
    sel = in_window & has_ref
    if not np.any(sel):
        raise ConfigError(f"no /quad/state sample with a reference in the window "
                          f"[{start}, {end}] s (states span [{state_t[0]:.6g}, "
                          f"{state_t[-1]:.6g}] s)")
    t, position, ref = state_t[sel], state_pos[sel], reference[sel]
    tracking = metrics.tracking_metrics(t, position, ref)

    step: dict[str, Any] = {}
    for i, axis in enumerate(metrics.AXES):
        target, y0 = float(ref[0, i]), float(position[0, i])
        constant = float(np.ptp(ref[:, i])) <= CONSTANT_TOL
        if constant and abs(target - y0) >= STEP_MIN and t.size >= 2:
            step[axis] = metrics.step_metrics(t, position[:, i], target, y0,
                                              settle_band=SETTLE_BAND, t_step=float(t[0]))
        else:
            step[axis] = None

    # -- controls ----------------------------------------------------------------------------
    vehicle = _vehicle(config, warnings)
    lower, upper = vehicle.input_bounds()
    bounds_source = "vehicle" if "vehicle" in config else "paper"
    cfg_lower = _json_list(config, "input_bounds_lower", warnings)
    cfg_upper = _json_list(config, "input_bounds_upper", warnings)
    if cfg_lower is not None and cfg_upper is not None:
        if np.all(cfg_lower < cfg_upper):
            lower, upper, bounds_source = cfg_lower, cfg_upper, "run_config"
        else:
            warnings.append("run_config input bounds have lower >= upper; ignored")
    elif (cfg_lower is None) != (cfg_upper is None):
        warnings.append("run_config has only one of input_bounds_lower/upper; ignored")
    u_hover = np.array([vehicle.hover_thrust, 0.0, 0.0, 0.0])

    # The controller's final safe command on shutdown is not part of the run: it answers no
    # measurement.
    controls = [m for m in decoded["control"] if m.header.frame_id != SAFE_STOP_FRAME]
    control_t = np.zeros(0)
    control_u = np.zeros((0, 4))
    control: dict[str, Any] | None = None
    if controls:
        c_ns = np.array([_stamp_ns(m.header.stamp) for m in controls], dtype=np.int64)
        c_u = np.array([[m.u1, m.u2, m.u3, m.u4] for m in controls], dtype=float)
        ok = np.all(np.isfinite(c_u), axis=1)
        if not np.all(ok):
            warnings.append(f"/quad/control: {int(np.count_nonzero(~ok))} non-finite input(s) "
                            "ignored")
            c_ns, c_u = c_ns[ok], c_u[ok]
        if c_ns.size:
            order = _sorted_unique(c_ns, "/quad/control", warnings)
            c_t, c_u = c_ns[order] * 1e-9, c_u[order]
            mask = _window_mask(c_t, start, end)
            control_t, control_u = c_t[mask], c_u[mask]
        if control_t.size:
            control = {"samples": int(control_t.size)}
            control.update(metrics.control_metrics(control_t, control_u, lower, upper,
                                                   u_hover=u_hover))
        else:
            warnings.append("/quad/control: no usable input in the window")
    else:
        warnings.append("no /quad/control messages: control figures omitted")

    # -- solver ------------------------------------------------------------------------------
    statuses = decoded["status"]
    solve_times = np.zeros(0)
    solver: dict[str, Any] | None = None
    if statuses:
        s_ns = np.array([_stamp_ns(m.header.stamp) for m in statuses], dtype=np.int64)
        s_t = s_ns * 1e-9
        in_status_window = _window_mask(s_t, start, end)
        chosen = [m for m, keep in zip(statuses, in_status_window, strict=True) if keep]
        times = np.array([float(m.solve_time) for m in chosen], dtype=float)
        good = np.isfinite(times) & (times >= 0.0)
        if not np.all(good):
            warnings.append(f"/quad/mpc/status: {int(np.count_nonzero(~good))} invalid "
                            "solve_time value(s) ignored in the solve-time figures")
        if chosen:
            solve_times = times[good]
            solver = metrics.solver_metrics(
                [str(m.solver_status) or "none" for m in chosen],
                solve_times if np.all(good) else np.where(good, times, 0.0),
                [bool(m.fallback) for m in chosen])
            if not np.all(good):
                solver["solve_time"] = _percentiles(solve_times)
            modes: dict[str, int] = {}
            for m in chosen:
                name = MODE_NAMES.get(int(m.mode), f"mode_{int(m.mode)}")
                modes[name] = modes.get(name, 0) + 1
            solver["mode_counts"] = modes
            solver["clipped_count"] = sum(bool(m.clipped) for m in chosen)
            step_times = np.array([float(m.step_time) for m in chosen], dtype=float)
            solver["step_time"] = _percentiles(step_times[np.isfinite(step_times)])
            iterations = np.array([int(m.iterations) for m in chosen], dtype=float)
            solver["iterations"] = {"mean": float(np.mean(iterations)),
                                    "max": int(np.max(iterations))}
            last = statuses[-1]
            solver["totals"] = {"solver_failures": int(last.solver_failures_total),
                                "fallbacks": int(last.fallbacks_total),
                                "rejected_inputs": int(last.rejected_inputs_total)}
        else:
            warnings.append("/quad/mpc/status: no message in the window")
    else:
        warnings.append("no /quad/mpc/status messages: solver figures omitted")

    used = sorted({int(i) for i in active[sel]})
    start_ns, end_ns = reader.start_time_ns, reader.end_time_ns
    data = {
        "schema": JSON_SCHEMA,
        "bag": {
            "path": str(reader.path),
            "truncated": bool(reader.truncated),
            "counts": dict(sorted(reader.counts.items())),
            "library": reader.library,
        },
        "run_config": dict(sorted(config.items())),
        "window": {
            "start": start, "end": end,
            "t_first": float(t[0]), "t_last": float(t[-1]),
            "samples": int(t.size),
            "samples_without_reference": int(np.count_nonzero(in_window & ~has_ref)),
        },
        "duration": {
            "sim": float(state_t[-1] - state_t[0]),
            "wall": (end_ns - start_ns) * 1e-9 if start_ns is not None else 0.0,
        },
        "reference": {
            "messages": len(decoded["reference"]),
            "revisions_used": [revisions[i].revision for i in used],
            "name": revisions[used[-1]].name if used else "",
        },
        "tracking": tracking,
        "step": step,
        "control": None if control is None else {
            "bounds": {"lower": [float(v) for v in lower], "upper": [float(v) for v in upper],
                       "source": bounds_source},
            **control},
        "solver": solver,
        "warnings": list(warnings),
    }
    return AnalysisResult(data=data, t=t, position=position, reference=ref,
                          control_t=control_t, control_u=control_u,
                          lower=np.asarray(lower, float), upper=np.asarray(upper, float),
                          solve_times=solve_times, warnings=warnings)


# ------------------------------------------------------------------------------ report text
def _fmt(value: Any, scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "n/a"
    return f"{value * scale:.{digits}g}"


def format_report(result: AnalysisResult) -> str:
    """Human-readable tables of a result (what ``analyze`` prints)."""
    d = result.data
    lines = [f"bag: {d['bag']['path']}" + ("  [DAMAGED: readable part only]"
                                           if d["bag"]["truncated"] else "")]
    w = d["window"]
    lines.append(f"window: {w['t_first']:.6g} .. {w['t_last']:.6g} s, {w['samples']} state "
                 f"samples ({w['samples_without_reference']} without reference); run "
                 f"{d['duration']['sim']:.6g} s sim, {d['duration']['wall']:.6g} s wall")
    ref = d["reference"]
    lines.append(f"reference: {ref['name'] or '(unnamed)'}, revisions used "
                 f"{ref['revisions_used']}")
    lines.append("")
    lines.append(f"{'tracking':<10}{'RMSE [m]':>11}{'NRMSE rms %':>13}{'NRMSE rng %':>13}"
                 f"{'max |e| [m]':>13}{'mean e [m]':>12}")
    for axis in metrics.AXES:
        m = d["tracking"][axis]
        lines.append(f"{axis:<10}{_fmt(m['rmse']):>11}{_fmt(m['nrmse_rms_pct']):>13}"
                     f"{_fmt(m['nrmse_range_pct']):>13}{_fmt(m['max_abs_error']):>13}"
                     f"{_fmt(m['mean_error']):>12}")
    m = d["tracking"]["xyz"]
    lines.append(f"{'|e| 3-D':<10}{_fmt(m['rmse']):>11}{'':>13}{'':>13}"
                 f"{_fmt(m['max_abs_error']):>13}")
    steps = {a: s for a, s in d["step"].items() if s is not None}
    if steps:
        lines.append("")
        lines.append(f"{'step':<10}{'size [m]':>10}{'settling [s]':>14}{'overshoot %':>13}"
                     f"{'rise [s]':>10}{'final e [m]':>13}")
        for axis, s in steps.items():
            lines.append(f"{axis:<10}{_fmt(s['step_size']):>10}{_fmt(s['settling_time']):>14}"
                         f"{_fmt(s['overshoot_pct']):>13}{_fmt(s['rise_time']):>10}"
                         f"{_fmt(s['steady_state_error']):>13}")
    c = d["control"]
    if c is not None:
        lines.append("")
        lines.append(f"controls ({c['samples']} samples, bounds from {c['bounds']['source']})")
        lines.append(f"{'input':<8}{'effort':>11}{'rms':>10}{'max |u|':>10}{'at upper %':>12}"
                     f"{'at lower %':>12}{'outside %':>11}")
        for ch in ("u1", "u2", "u3", "u4"):
            m = c[ch]
            lines.append(f"{ch:<8}{_fmt(m['effort']):>11}{_fmt(m['rms']):>10}"
                         f"{_fmt(m['max_abs']):>10}{_fmt(m['at_upper_fraction'], 100):>12}"
                         f"{_fmt(m['at_lower_fraction'], 100):>12}"
                         f"{_fmt(m['outside_fraction'], 100):>11}")
    s = d["solver"]
    if s is not None:
        lines.append("")
        st = s["solve_time"]
        lines.append(f"solver: {s['n']} steps; solve time p50 {_fmt(st and st['p50'], 1e3)} ms,"
                     f" p99 {_fmt(st and st['p99'], 1e3)} ms, max {_fmt(st and st['max'], 1e3)}"
                     f" ms; fallbacks {s['fallback_count']} "
                     f"({_fmt(s['fallback_fraction'], 100, 3)} %); clipped "
                     f"{s['clipped_count']}")
        lines.append("  status: " + ", ".join(f"{k} {v}" for k, v in s["status_counts"].items()))
        lines.append("  modes: " + ", ".join(f"{k} {v}" for k, v in s["mode_counts"].items()))
    return "\n".join(lines)
