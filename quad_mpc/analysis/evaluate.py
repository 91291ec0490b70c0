"""RunData -> AnalysisResult: the figures of one run (ROS-free).

:func:`evaluate` takes a :class:`~quad_mpc.rundata.RunData` (from a bag or from the in-process
loop) and computes, with the functions of :mod:`quad_mpc.metrics`:

- tracking of the states against the reference. The error is taken at every state sample (the
  fine grid), with the reference revision applied at that sample's stamp
  (:meth:`RunData.evaluate_reference`); samples before any revision is effective have no
  reference and are not evaluated;
- step metrics (settling time, overshoot, ...) of every axis whose reference is constant over
  the evaluated samples and differs from the starting position by at least :data:`STEP_MIN` m;
- control effort and constraint usage of the inputs;
- solver statistics of the controller's status log;
- run durations and the run configuration.

All times are seconds of the stamp time base (simulation time when the run uses ``/clock``).
Every key of :meth:`AnalysisResult.to_json` is documented in docs/bags.md.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quad_mpc import metrics
from quad_mpc.rundata import RunData, StatusLog
from quad_mpc.bag.errors import BagError
from quad_mpc.topics import GRAPH, NAMESPACE
from quad_sim.errors import ConfigError

__all__ = ["AnalysisResult", "CONSTANT_TOL", "JSON_SCHEMA", "MODE_NAMES", "SETTLE_BAND",
           "STEP_MIN", "check_window", "evaluate"]

#: Identifies the layout of :meth:`AnalysisResult.to_json` (bumped on incompatible changes).
JSON_SCHEMA = "quad_mpc.analysis/1"

#: Smallest |reference - initial position| [m] for which an axis counts as a step.
STEP_MIN = 0.01

#: A reference axis whose range over the evaluated samples is at most this [m] is constant.
CONSTANT_TOL = 1e-9

#: Settling band of the step metrics, fraction of the step size (the usual 2 %).
SETTLE_BAND = 0.02

#: Names of quad_msgs/MpcStatus ``mode`` values (the MODE_* constants, lower case).
MODE_NAMES = {0: "mpc", 1: "shifted_plan", 2: "fallback_lqr", 3: "no_reference",
              4: "stale_reference", 5: "stale_state", 6: "invalid_input"}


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
        Stamps of the control inputs in the window [s] (empty without controls).
    control_u : ndarray, shape (k, 4)
        u1..u4 (N, N, N, N m).
    lower, upper : ndarray, shape (4,)
        Input bounds used for the constraint figures.
    solve_times : ndarray, shape (m,)
        Valid solve time of every status entry in the window [s].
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


def check_window(start: float | None, end: float | None) -> None:
    """Raise ConfigError unless ``start``/``end`` are None or finite with start <= end [s]."""
    for name, value in (("start", start), ("end", end)):
        if value is not None and not (isinstance(value, (int, float))
                                      and math.isfinite(value)):
            raise ConfigError(f"--{name} must be a finite number of seconds, got {value!r}")
    if start is not None and end is not None and start > end:
        raise ConfigError(f"--start {start} s is after --end {end} s")


def _window_mask(t: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    mask = np.ones(t.size, dtype=bool)
    if start is not None:
        mask &= t >= start
    if end is not None:
        mask &= t <= end
    return mask


def _percentiles(values: np.ndarray) -> dict[str, float] | None:
    if values.size == 0:
        return None
    return {"p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99)),
            "max": float(np.max(values)), "mean": float(np.mean(values))}


def step_figures(t: np.ndarray, position: np.ndarray, reference: np.ndarray
                 ) -> dict[str, dict[str, Any] | None]:
    """Step metrics per axis (None where the reference is no step from the start).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s]; the step starts at ``t[0]``.
    position, reference : ndarray, shape (n, 3)
        NED position and reference [m].
    """
    step: dict[str, Any] = {}
    for i, axis in enumerate(metrics.AXES):
        target, y0 = float(reference[0, i]), float(position[0, i])
        constant = float(np.ptp(reference[:, i])) <= CONSTANT_TOL
        if constant and abs(target - y0) >= STEP_MIN and t.size >= 2:
            step[axis] = metrics.step_metrics(t, position[:, i], target, y0,
                                              settle_band=SETTLE_BAND, t_step=float(t[0]))
        else:
            step[axis] = None
    return step


def _topic(run: RunData, role: str) -> str:
    """The run's topic of ``role`` (its vehicle namespace; the default one in process)."""
    return GRAPH[role].resolve(run.source.namespace or NAMESPACE)


def control_figures(run: RunData, start: float | None, end: float | None,
                    warnings: list[str]) -> tuple[np.ndarray, np.ndarray, dict[str, Any] | None]:
    """Control times (k,) and inputs (k, 4) in the window and their figures (None: none)."""
    if not run.control_messages:
        warnings.append(f"no {_topic(run, 'control')} messages: control figures omitted")
        return np.zeros(0), np.zeros((0, 4)), None
    control_t, control_u = np.zeros(0), np.zeros((0, 4))
    if run.control_t.size:
        mask = _window_mask(run.control_t, start, end)
        control_t, control_u = run.control_t[mask], run.controls[mask]
    if not control_t.size:
        warnings.append(f"{_topic(run, 'control')}: no usable input in the window")
        return control_t, control_u, None
    u_hover = np.array([run.vehicle.hover_thrust, 0.0, 0.0, 0.0])
    control: dict[str, Any] = {"samples": int(control_t.size)}
    control.update(metrics.control_metrics(control_t, control_u, run.lower, run.upper,
                                           u_hover=u_hover))
    return control_t, control_u, {
        "bounds": {"lower": [float(v) for v in run.lower],
                   "upper": [float(v) for v in run.upper], "source": run.bounds_source},
        **control}


def solver_figures(log: StatusLog | None, start: float | None, end: float | None,
                   warnings: list[str], topic: str = "/quad/mpc/status"
                   ) -> tuple[np.ndarray, dict[str, Any] | None]:
    """Valid solve times (m,) [s] of the entries in the window and the solver figures
    (``topic``: the status topic, named in the warnings)."""
    if log is None or not len(log):
        warnings.append(f"no {topic} messages: solver figures omitted")
        return np.zeros(0), None
    keep = _window_mask(log.t, start, end)
    if not np.any(keep):
        warnings.append(f"{topic}: no message in the window")
        return np.zeros(0), None
    times = log.solve_time[keep]
    good = np.isfinite(times) & (times >= 0.0)
    if not np.all(good):
        warnings.append(f"{topic}: {int(np.count_nonzero(~good))} invalid "
                        "solve_time value(s) ignored in the solve-time figures")
    solve_times = times[good]
    statuses = [s for s, k in zip(log.solver_status, keep, strict=True) if k]
    solver = metrics.solver_metrics(statuses,
                                    solve_times if np.all(good) else np.where(good, times, 0.0),
                                    [bool(f) for f in log.fallback[keep]])
    if not np.all(good):
        solver["solve_time"] = _percentiles(solve_times)
    if log.mode is not None:
        modes: dict[str, int] = {}
        for mode in log.mode[keep]:
            name = MODE_NAMES.get(int(mode), f"mode_{int(mode)}")
            modes[name] = modes.get(name, 0) + 1
        solver["mode_counts"] = modes
    if log.clipped is not None:
        solver["clipped_count"] = int(np.count_nonzero(log.clipped[keep]))
    if log.step_time is not None:
        step_times = log.step_time[keep]
        solver["step_time"] = _percentiles(step_times[np.isfinite(step_times)])
    if log.iterations is not None:
        iterations = log.iterations[keep].astype(float)
        solver["iterations"] = {"mean": float(np.mean(iterations)),
                                "max": int(np.max(iterations))}
    if log.totals is not None:
        solver["totals"] = dict(log.totals)
    return solve_times, solver


def evaluate(run: RunData, start: float | None = None,
             end: float | None = None) -> AnalysisResult:
    """The figures of one run.

    Parameters
    ----------
    run : RunData
        From :func:`quad_mpc.analysis.extract.extract` or :func:`quad_mpc.closed_loop.run`.
    start, end : float, optional
        Evaluation window [s] in the stamp time base; default: everything.

    Returns
    -------
    AnalysisResult
        Its warnings are the run's followed by those of the evaluation.

    Raises
    ------
    BagError
        No state sample lies after the first reference revision became effective.
    ConfigError
        Bad window (start > end, not finite, no samples in it).
    """
    check_window(start, end)
    warnings = list(run.warnings)
    state_t = run.t
    reference, active = run.evaluate_reference()
    has_ref = active >= 0
    if not np.any(has_ref):
        raise BagError(f"{run.source.path}: no {_topic(run, 'state')} sample lies after the first "
                       "reference revision became effective")
    in_window = _window_mask(state_t, start, end)
    sel = in_window & has_ref
    if not np.any(sel):
        raise ConfigError(f"no {_topic(run, 'state')} sample with a reference in the window "
                          f"[{start}, {end}] s (states span [{state_t[0]:.6g}, "
                          f"{state_t[-1]:.6g}] s)")
    t, position, ref = state_t[sel], run.states[sel, 0:3], reference[sel]
    control_t, control_u, control = control_figures(run, start, end, warnings)
    solve_times, solver = solver_figures(run.status, start, end, warnings,
                                         _topic(run, "status"))
    used = sorted({int(i) for i in active[sel]})
    data = {
        "schema": JSON_SCHEMA,
        "bag": {"path": run.source.path, "truncated": run.source.truncated,
                "counts": dict(run.source.counts), "library": run.source.library,
                "namespace": run.source.namespace or NAMESPACE},
        "run_config": dict(sorted(run.config.items())),
        "window": {
            "start": start, "end": end,
            "t_first": float(t[0]), "t_last": float(t[-1]),
            "samples": int(t.size),
            "samples_without_reference": int(np.count_nonzero(in_window & ~has_ref)),
        },
        "duration": {"sim": float(state_t[-1] - state_t[0]), "wall": run.wall_time},
        "reference": {
            "messages": run.reference_messages,
            "revisions_used": [run.references[i].revision for i in used],
            "name": run.references[used[-1]].name if used else "",
        },
        "tracking": metrics.tracking_metrics(t, position, ref),
        "step": step_figures(t, position, ref),
        "control": control,
        "solver": solver,
        "warnings": list(warnings),
    }
    return AnalysisResult(data=data, t=t, position=position, reference=ref,
                          control_t=control_t, control_u=control_u,
                          lower=np.asarray(run.lower, float), upper=np.asarray(run.upper, float),
                          solve_times=solve_times, warnings=warnings)
