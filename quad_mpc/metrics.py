"""Offline performance metrics on plain arrays (no ROS, no bag reading here).

Every quantity is defined in its function's docstring and in docs/trajectories.md ("Metrics").
Inputs are validated: empty arrays, mismatched lengths, wrong shapes or NaN/inf raise
:class:`~quad_sim.errors.ConfigError` naming the argument. Outputs are plain dicts of Python
floats/ints/None, ready for YAML/JSON reports; a ratio whose denominator is zero is None (n/a).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from quad_sim.errors import ConfigError

__all__ = ["AXES", "tracking_metrics", "step_metrics", "control_metrics", "control_norm",
           "solver_metrics"]

AXES = ("x", "y", "z")
CHANNELS = ("u1", "u2", "u3", "u4")
ZERO_DENOMINATOR = 1e-12
"""A normalising denominator at or below this (in the data's unit) counts as zero -> None."""


# ============================================================================ validation
def as_array(name: str, value: Any, ndim: int, cols: int | None = None,
             n: int | None = None, allow_nonfinite: bool = False,
             n_of: str = "the time array") -> np.ndarray:
    """Convert and validate a float array (shared with quad_mpc.plots).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    ndim : int
        Required number of dimensions (1 or 2).
    cols : int, optional
        Required number of columns (2-D only).
    n : int, optional
        Required number of rows (matches another argument).
    allow_nonfinite : bool
        Accept NaN/inf (default: reject).
    n_of : str
        What ``n`` is the length of (for the error message).
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be an array of numbers, got {type(value).__name__}") \
            from None
    want = "(n,)" if ndim == 1 else f"(n, {cols if cols is not None else 'm'})"
    if a.ndim != ndim or (cols is not None and a.shape[1] != cols):
        raise ConfigError(f"{name} must have shape {want}, got {a.shape}")
    if a.shape[0] == 0:
        raise ConfigError(f"{name} is empty; at least one sample is needed")
    if n is not None and a.shape[0] != n:
        raise ConfigError(f"{name} has {a.shape[0]} samples but {n_of} has {n}")
    if not allow_nonfinite and not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ConfigError(f"{name} contains {bad} NaN/inf value(s); metrics need finite data")
    return a


def as_time(t: Any, name: str = "t") -> np.ndarray:
    """Validate a strictly increasing 1-D time array [s]."""
    a = as_array(name, t, 1)
    if a.size > 1 and not np.all(np.diff(a) > 0.0):
        k = int(np.argmax(np.diff(a) <= 0.0))
        raise ConfigError(f"{name} must be strictly increasing; {name}[{k + 1}]={a[k + 1]} <= "
                          f"{name}[{k}]={a[k]}")
    return a


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return v


def _ratio_pct(num: float, den: float) -> float | None:
    return None if den <= ZERO_DENOMINATOR else 100.0 * num / den


# ============================================================================ tracking
def tracking_metrics(t: Any, position: Any, reference: Any, t_start: float | None = None,
                     t_end: float | None = None) -> dict[str, dict[str, float | None]]:
    """Tracking error statistics per axis.

    With e_k = position_k - reference_k over the samples k with t_start <= t_k <= t_end
    (all samples by default), per axis:

    - ``rmse`` [m] = sqrt(mean_k e_k^2) (sample mean: the grid is assumed uniform);
    - ``nrmse_rms_pct`` [%] = 100 rmse / sqrt(mean_k r_k^2) (RMS of the reference);
    - ``nrmse_range_pct`` [%] = 100 rmse / (max_k r_k - min_k r_k) (range of the reference);
      either is None when its denominator is <= 1e-12 m (e.g. a constant-altitude reference
      has no z range);
    - ``max_abs_error`` [m] = max_k |e_k|;
    - ``mean_error`` [m] = mean_k e_k (bias).

    Key ``"xyz"`` holds ``rmse`` = sqrt(mean_k |e_k|^2) and ``max_abs_error`` = max_k |e_k|
    of the 3-D error vector.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing times [s].
    position, reference : array_like, shape (n, 3)
        Actual and reference NED positions [m].
    t_start, t_end : float, optional
        Evaluation window [s] (e.g. to skip an initial transient).

    Returns
    -------
    dict
        ``{"x": {...}, "y": {...}, "z": {...}, "xyz": {"rmse": .., "max_abs_error": ..}}``.
    """
    tt = as_time(t)
    pos = as_array("position", position, 2, 3, tt.size)
    ref = as_array("reference", reference, 2, 3, tt.size)
    lo = -math.inf if t_start is None else _finite("t_start", t_start)
    hi = math.inf if t_end is None else _finite("t_end", t_end)
    sel = (tt >= lo) & (tt <= hi)
    if not np.any(sel):
        raise ConfigError(f"no samples in the window [{lo}, {hi}] s (data spans "
                          f"[{tt[0]}, {tt[-1]}] s)")
    e = pos[sel] - ref[sel]
    r = ref[sel]
    out: dict[str, dict[str, float | None]] = {}
    for i, axis in enumerate(AXES):
        rmse = float(np.sqrt(np.mean(e[:, i] ** 2)))
        rms_ref = float(np.sqrt(np.mean(r[:, i] ** 2)))
        range_ref = float(np.max(r[:, i]) - np.min(r[:, i]))
        out[axis] = {
            "rmse": rmse,
            "nrmse_rms_pct": _ratio_pct(rmse, rms_ref),
            "nrmse_range_pct": _ratio_pct(rmse, range_ref),
            "max_abs_error": float(np.max(np.abs(e[:, i]))),
            "mean_error": float(np.mean(e[:, i])),
        }
    norm = np.linalg.norm(e, axis=1)
    out["xyz"] = {"rmse": float(np.sqrt(np.mean(norm ** 2))),
                  "max_abs_error": float(np.max(norm))}
    return out


# ============================================================================ step response
def _first_crossing(t: np.ndarray, s: np.ndarray, level: float) -> float | None:
    """First time s reaches ``level`` from below, linearly interpolated; None if never."""
    idx = np.nonzero(s >= level)[0]
    if idx.size == 0:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    frac = (level - s[k - 1]) / (s[k] - s[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def step_metrics(t: Any, y: Any, target: float, y0: float, settle_band: float = 0.02,
                 t_step: float | None = None) -> dict[str, float | None]:
    """Step-response figures of one output (one axis).

    With step size D = target - y0 (must be nonzero), normalised response
    s_k = (y_k - y0) / D and error e_k = y_k - target, using samples with t_k >= t_step:

    - ``settling_time`` [s]: time from t_step after which |e| <= settle_band |D| for every
      remaining sample; the entry into the band is interpolated linearly between the last
      sample outside and the first inside. 0 if every sample is inside; None if the last
      sample is outside (never settles).
    - ``overshoot_pct`` [%] = 100 max(0, max_k s_k - 1).
    - ``peak_time`` [s]: time from t_step of max_k s_k when there is overshoot, else None.
    - ``rise_time`` [s]: time between s first reaching 0.1 and first reaching 0.9 (each
      interpolated linearly); None if s never reaches 0.9.
    - ``steady_state_error`` = e at the last sample (unit of y); ``step_size`` = D.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing times [s].
    y : array_like, shape (n,)
        Output (e.g. x position [m]).
    target, y0 : float
        Final reference value and value before the step.
    settle_band : float
        Band half-width as a fraction of |D| (0 < band < 1; 0.02 = the usual 2 %).
    t_step : float, optional
        Time of the step [s]; default t[0].
    """
    tt = as_time(t)
    yy = as_array("y", y, 1, n=tt.size)
    target, y0 = _finite("target", target), _finite("y0", y0)
    band = _finite("settle_band", settle_band)
    if not 0.0 < band < 1.0:
        raise ConfigError(f"settle_band must be in (0, 1), got {settle_band}")
    step = target - y0
    if step == 0.0:
        raise ConfigError("target equals y0: a step of size zero has no step metrics")
    ts = float(tt[0]) if t_step is None else _finite("t_step", t_step)
    sel = tt >= ts
    if not np.any(sel):
        raise ConfigError(f"no samples at or after t_step={ts} s (data ends at {tt[-1]} s)")
    tt, yy = tt[sel], yy[sel]
    s = (yy - y0) / step
    e = yy - target
    half = band * abs(step)

    inside = np.abs(e) <= half
    settling: float | None
    if not inside[-1]:
        settling = None
    else:
        outside = np.nonzero(~inside)[0]
        if outside.size == 0:
            settling = 0.0
        else:
            k = int(outside[-1])
            level = half if e[k] > 0.0 else -half
            frac = (level - e[k]) / (e[k + 1] - e[k])
            settling = float(tt[k] + frac * (tt[k + 1] - tt[k]) - ts)

    peak = int(np.argmax(s))
    over = max(0.0, float(s[peak]) - 1.0)
    t10, t90 = _first_crossing(tt, s, 0.1), _first_crossing(tt, s, 0.9)
    return {
        "settling_time": settling,
        "overshoot_pct": 100.0 * over,
        "peak_time": float(tt[peak] - ts) if over > 0.0 else None,
        "rise_time": (t90 - t10) if (t10 is not None and t90 is not None) else None,
        "steady_state_error": float(e[-1]),
        "step_size": step,
    }


# ============================================================================ control effort
def control_norm(u: Any) -> np.ndarray:
    """u_norm(t_k) = ||u_k||_2 = sqrt(u1^2 + u2^2 + u3^2 + u4^2) (the paper's Figure 4 curve).

    Mixed units (N and N m), like the paper's plot.

    Parameters
    ----------
    u : array_like, shape (n, 4)

    Returns
    -------
    ndarray, shape (n,)
    """
    return np.linalg.norm(as_array("u", u, 2, 4), axis=1)


def control_metrics(t: Any, u: Any, lower: Any, upper: Any, u_hover: Any = None,
                    near_fraction: float = 0.01) -> dict[str, dict[str, float]]:
    """Control effort and constraint usage per input channel.

    u is treated as zero-order hold: u_k acts on [t_k, t_(k+1)), so integrals are
    sum_k f(u_k) (t_(k+1) - t_k) over k = 0..n-2 (0 for a single sample). Per channel j:

    - ``effort`` = integral |u_j - u_hover_j| dt (N s or N m s);
    - ``rms`` = sqrt(mean_k u_jk^2); ``rms_deviation`` = sqrt(mean_k (u_jk - u_hover_j)^2);
    - ``max_abs`` = max_k |u_jk|;
    - ``at_upper_fraction`` / ``at_lower_fraction``: fraction of samples with
      u_jk >= upper_j - near_fraction (upper_j - lower_j) (resp. <= lower_j + ...): how much of
      the time the constraint is active (0 for an infinite bound; with one infinite bound
      the tolerance is 0);
    - ``outside_fraction``: fraction of samples beyond a bound by more than 1e-9 of the range
      (should be 0 for a bounded controller).

    Key ``"norm"`` describes u_norm = ||u_k||_2 (see :func:`control_norm`): ``max``, ``mean``
    (sample mean) and ``integral`` (zero-order hold).

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing times [s].
    u : array_like, shape (n, 4)
        Inputs (u1 [N], u2 [N], u3 [N], u4 [N m]).
    lower, upper : array_like, shape (4,)
        Bounds, lower < upper (+-inf allowed).
    u_hover : array_like, shape (4,), optional
        Reference input for ``effort``/``rms_deviation`` (e.g. hover (m g, 0, 0, 0));
        default zeros.
    near_fraction : float
        "At the bound" tolerance as a fraction of the bound range, in [0, 0.5).
    """
    tt = as_time(t)
    uu = as_array("u", u, 2, 4, tt.size)
    lo = as_array("lower", lower, 1, allow_nonfinite=True)
    hi = as_array("upper", upper, 1, allow_nonfinite=True)
    for name, b in (("lower", lo), ("upper", hi)):
        if b.shape != (4,):
            raise ConfigError(f"{name} must have shape (4,), got {b.shape}")
        if np.any(np.isnan(b)):
            raise ConfigError(f"{name} contains NaN")
    if not np.all(lo < hi):
        raise ConfigError(f"need lower < upper for every channel, got lower={lo.tolist()}, "
                          f"upper={hi.tolist()}")
    uh = np.zeros(4) if u_hover is None else as_array("u_hover", u_hover, 1)
    if uh.shape != (4,):
        raise ConfigError(f"u_hover must have shape (4,), got {uh.shape}")
    nf = _finite("near_fraction", near_fraction)
    if not 0.0 <= nf < 0.5:
        raise ConfigError(f"near_fraction must be in [0, 0.5), got {near_fraction}")

    w = np.diff(tt)  # zero-order-hold weights of samples 0..n-2
    span = hi - lo
    out: dict[str, dict[str, float]] = {}
    for j, ch in enumerate(CHANNELS):
        uj = uu[:, j]
        dev = uj - uh[j]
        # With an infinite range there is no scale for "near": count only samples at/beyond.
        finite_span = bool(np.isfinite(span[j]))
        tol = nf * span[j] if finite_span else 0.0
        eps = 1e-9 * span[j] if finite_span else 0.0
        at_hi = np.mean(uj >= hi[j] - tol) if np.isfinite(hi[j]) else 0.0
        at_lo = np.mean(uj <= lo[j] + tol) if np.isfinite(lo[j]) else 0.0
        out[ch] = {
            "effort": float(np.sum(np.abs(dev[:-1]) * w)),
            "rms": float(np.sqrt(np.mean(uj ** 2))),
            "rms_deviation": float(np.sqrt(np.mean(dev ** 2))),
            "max_abs": float(np.max(np.abs(uj))),
            "at_upper_fraction": float(at_hi),
            "at_lower_fraction": float(at_lo),
            "outside_fraction": float(np.mean((uj > hi[j] + eps) | (uj < lo[j] - eps))),
        }
    un = np.linalg.norm(uu, axis=1)
    out["norm"] = {"max": float(np.max(un)), "mean": float(np.mean(un)),
                   "integral": float(np.sum(un[:-1] * w))}
    return out


# ============================================================================ solver
def solver_metrics(statuses: Sequence[Any], solve_times: Any,
                   fallbacks: int | Sequence[Any] | None = None) -> dict[str, Any]:
    """Solver health over a run.

    - ``n``: number of control steps (= len(statuses));
    - ``status_counts``: {str(status): count}, statuses as given (codes or strings);
    - ``solve_time``: ``p50``, ``p99`` (numpy linear-interpolation percentiles), ``max``,
      ``mean`` of the solve times [s];
    - ``fallback_count``: steps that used a fallback (int given as is, or the number of true
      entries of a per-step sequence); ``fallback_fraction`` = fallback_count / n.

    Parameters
    ----------
    statuses : sequence, length n
        Solver status per step (int codes or strings).
    solve_times : array_like, shape (n,)
        Wall-clock solve time per step [s], finite and >= 0.
    fallbacks : int or sequence of bool (length n), optional
        Fallback count or per-step flags; default 0.
    """
    if isinstance(statuses, (str, bytes)) or not hasattr(statuses, "__len__"):
        raise ConfigError("statuses must be a sequence (one status per step)")
    n = len(statuses)
    if n == 0:
        raise ConfigError("statuses is empty; at least one control step is needed")
    st = as_array("solve_times", solve_times, 1, n=n, n_of="statuses")
    if np.any(st < 0.0):
        raise ConfigError("solve_times must be >= 0 s")
    counts: dict[str, int] = {}
    for s in statuses:
        key = str(s.item() if hasattr(s, "item") else s)
        counts[key] = counts.get(key, 0) + 1
    if fallbacks is None:
        nfb = 0
    elif isinstance(fallbacks, (int, np.integer)) and not isinstance(fallbacks, bool):
        nfb = int(fallbacks)
        if not 0 <= nfb <= n:
            raise ConfigError(f"fallback count must be in [0, {n}], got {nfb}")
    else:
        fb = as_array("fallbacks", fallbacks, 1, n=n, n_of="statuses")
        nfb = int(np.count_nonzero(fb))
    return {
        "n": n,
        "status_counts": counts,
        "solve_time": {"p50": float(np.percentile(st, 50)), "p99": float(np.percentile(st, 99)),
                       "max": float(np.max(st)), "mean": float(np.mean(st))},
        "fallback_count": nfb,
        "fallback_fraction": nfb / n,
    }

