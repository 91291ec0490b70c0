"""AnalysisResult -> text: the tables ``analyze`` prints."""

from __future__ import annotations

from typing import Any

from quad_mpc import metrics
from quad_mpc.analysis.evaluate import AnalysisResult

__all__ = ["format_report"]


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
