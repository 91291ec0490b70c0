"""Records -> report.md + report.json. Every sentence with a number or a comparison is built
from the records it describes (the ``claim_*`` functions), so a changed result changes it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from quad_mpc.analysis.verdict import thresholds_text
from quad_mpc.tools.reproduce.cases import (D_SWEEP, PAPER_FIG3, PAPER_TABLE2, PRESETS,
                                            TRAJECTORIES)
from quad_mpc.tools.reproduce.runner import HEADLINE, SECONDARY

__all__ = ["claim_fig2", "claim_fig3", "claim_paths", "claim_ratio", "claim_under_5",
           "write_report", "yaw_authority_pct"]

HEADLINE_NAME = "RMSE / RMS(reference) x 100"
SECONDARY_NAME = "RMSE / range(reference) x 100"


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}f}"


def _level(r: dict) -> str:
    return r.get("verdict", {}).get("level", "lost")


def _cells(r: dict | None, key: str) -> list[str]:
    if r is None or "tracking" not in r:
        return ["-"] * 3
    cells = [_fmt(r["tracking"][ax][key]) for ax in "xyz"]
    return [f"**LOST** {c}" for c in cells] if _level(r) == "lost" else cells


def _table2(results: list[dict]) -> dict:
    return {(r["labels"].get("trajectory"), r["labels"].get("preset"),
             r["labels"].get("disturbance")): r for r in results if r["group"] == "table2"}


# ---------------------------------------------------------------------------- claims
def claim_paths(results: list[dict]) -> str:
    """Which runs went through the ROS graph and which ran in process."""
    ros = [r for r in results if r["path"] == "ros"]
    local = [r for r in results if r["path"] != "ros"]
    parts = []
    if ros:
        checked = [r["in_process_max_diff"] for r in ros if r.get("in_process_max_diff")
                   is not None]
        parts.append(f"{len(ros)} run(s) went through the ROS graph (sim_node, mpc_node, "
                     "reference_node and recorder_node as separate processes in lockstep) and "
                     "were analysed offline from their bags" + (
                         f"; their RMSE differs from the in-process run of the same scenario "
                         f"by at most {max(checked):.1e} m ({len(checked)} checked)"
                         if checked else ""))
    if local:
        groups = sorted({r["group"] for r in local})
        parts.append(f"{len(local)} run(s) ({', '.join(groups)}) ran in process, without ROS "
                     "(the same core objects; `reproduce --full` runs them through the graph)")
    return ". ".join(parts) + "."


def claim_under_5(results: list[dict], preset: str = "paper") -> str:
    """The paper's "RMSE is less than 5 %" tested on our ``preset`` rows (headline %)."""
    vals = [(r["tracking"][ax][HEADLINE], r["name"], ax) for r in results
            if r["group"] == "table2" and r["labels"].get("preset") == preset
            and "tracking" in r and _level(r) != "lost" for ax in "xyz"
            if r["tracking"][ax][HEADLINE] is not None]
    if not vals:
        return f"No {preset}-configuration Table 2 run was analysed."
    over = [v for v in vals if v[0] >= 5.0]
    worst = max(vals)
    if not over:
        return (f"The paper's claim \"RMSE less than 5 %\" holds for all {len(vals)} axis "
                f"values of our {preset} configuration (largest {worst[0]:.2f} %, {worst[1]} "
                f"{worst[2]}).")
    return (f"The paper's claim \"RMSE less than 5 %\" does not hold for our {preset} "
            f"configuration: {len(over)} of {len(vals)} axis values are 5 % or more (largest "
            f"{worst[0]:.2f} %, {worst[1]} {worst[2]}: "
            + ", ".join(f"{n} {a} {v:.2f} %" for v, n, a in sorted(over, reverse=True)) + ").")


def claim_ratio(results: list[dict]) -> str:
    """How much our fast configuration changes the RMSE against the paper configuration."""
    t = _table2(results)
    ratios = []
    for traj in TRAJECTORIES:
        for dist in (False, True):
            p, f = t.get((traj, "paper", dist)), t.get((traj, "fast", dist))
            if not p or not f or "tracking" not in p or "tracking" not in f:
                continue
            if "lost" in (_level(p), _level(f)):
                continue
            for ax in "xyz":
                a, b = p["tracking"][ax]["rmse"], f["tracking"][ax]["rmse"]
                if b > 0:
                    ratios.append((a / b, f"{traj} {'with' if dist else 'without'} "
                                   f"disturbance, {ax}"))
    if not ratios:
        return "No pair of paper/fast runs to compare."
    lo, hi = min(ratios), max(ratios)
    worse = [r for r in ratios if r[0] < 1.0]
    return (f"Against the paper configuration, our fast configuration divides the RMSE by "
            f"{lo[0]:.2f} ({lo[1]}) to {hi[0]:.1f} ({hi[1]}) over {len(ratios)} axis values"
            + (f"; it is worse on {len(worse)} of them." if worse else
               "; it is better on every one."))


def yaw_authority_pct(results: list[dict], bias: float = 1.0) -> float | None:
    """A ``bias`` [N m] on u4 as a percentage of the yaw authority (the u4 bound of the
    vehicle the runs used: 2 kM omega_max^2)."""
    for r in results:
        bounds = (r.get("control") or {}).get("bounds")
        if bounds:
            return 100.0 * bias / float(bounds["upper"][3])
    return None


def claim_fig3(results: list[dict]) -> str:
    """What the paper claims for Figure 3, what we measure, and why."""
    rows = [r for r in results if r["group"] == "fig3" and "tracking" in r]
    if not rows:
        return "The disturbance sweep did not run."
    lines = [f"The paper states that the RMSE stays \"exactly the same\" at "
             f"{PAPER_FIG3['x']} / {PAPER_FIG3['y']} / {PAPER_FIG3['z']} % (x / y / z) for "
             f"disturbances {D_SWEEP[0]} to {D_SWEEP[-1]}, i.e. that the disturbance has no "
             "effect."]
    for ax in "xyz":
        vals = [(r["tracking"][ax][HEADLINE], r["labels"]["disturbance"]) for r in rows
                if r["tracking"][ax][HEADLINE] is not None]
        if not vals:
            continue
        seq = [v for v, _ in vals]
        mono = all(b >= a for a, b in zip(seq, seq[1:]))
        lines.append(f"Ours, {ax}: {min(vals)[0]:.2f} % (d = {min(vals)[1]}) to "
                     f"{max(vals)[0]:.2f} % (d = {max(vals)[1]}), "
                     + ("growing monotonically with d." if mono else
                        "not monotonic in d.") + " ")
    tilt = max((r["verdict"].get("max_tilt_deg") or 0.0, r["labels"]["disturbance"])
               for r in rows)
    sat = max((r["verdict"].get("saturation_fraction") or 0.0, r["labels"]["disturbance"])
              for r in rows)
    counts = {lvl: sum(_level(r) == lvl for r in rows) for lvl in ("ok", "degraded", "lost")}
    lines.append(f"The largest tilt is {tilt[0]:.0f} deg (d = {tilt[1]}); at d = {sat[1]} some "
                 f"input sits at its bound in {sat[0] * 100:.0f} % of the control steps. "
                 f"Verdicts: {counts['ok']} ok, {counts['degraded']} degraded, "
                 f"{counts['lost']} lost.")
    pct = yaw_authority_pct(results)
    if pct is not None:
        lines.append(f"Why: the disturbance is a bias on every input, u4 included. A 1 N m "
                     f"bias on u4 is {pct:.0f} % of the yaw authority (the u4 bound, 2 kM "
                     "omega_max^2, of this vehicle), so at the top of the sweep almost all of "
                     "the yaw moment goes to cancelling it, and the roll and pitch biases tilt "
                     "the vehicle far outside the hover model. A constant RMSE over this range "
                     "is not reproducible with a disturbance that reaches the plant; the "
                     "paper's disturbance apparently did not (its Table 2 columns with and "
                     "without disturbance are nearly equal too).")
    return " ".join(lines)


def claim_fig2(results: list[dict]) -> str:
    """The paper's Figure 2 trend (settling up, overshoot down with N) tested on our sweep."""
    rows = [r for r in results if r["group"] == "fig2" and "tracking" in r]
    if not rows:
        return "The N sweep did not run."
    lost = [str(r["labels"]["N"]) for r in rows if _level(r) == "lost"]
    good = [r for r in rows if _level(r) != "lost"]
    out = []
    if lost:
        out.append(f"N = {', '.join(lost)}: lost (left out of the trends and the figure's "
                   "scaling).")
    for key, word, paper_up in (("settling_time", "settling time", True),
                                ("overshoot_pct", "overshoot", False)):
        for ax in "xyz":
            seq = [((r.get("step") or {}).get(ax) or {}).get(key) for r in good]
            seq = [v for v in seq if v is not None]
            if len(seq) < 2:
                continue
            up = all(b >= a for a, b in zip(seq, seq[1:]))
            down = all(b <= a for a, b in zip(seq, seq[1:]))
            trend = "rises" if up and not down else "falls" if down and not up else \
                "is constant" if up and down else "is not monotonic"
            agree = (up and paper_up) or (down and not paper_up)
            out.append(f"{word} {ax} {trend} with N ({seq[0]:.2f} .. {seq[-1]:.2f})"
                       f"{'' if agree else ' (the paper: ' + ('rises' if paper_up else 'falls') + ')'}.")
    return " ".join(out)


# ---------------------------------------------------------------------------- report
def write_report(out: Path, results: list[dict], wall: float, provenance: dict,
                 quick: bool = False, figures: dict | None = None) -> Path:
    """report.md + report.json in ``out``; returns the report.md path."""
    figures = figures or {}
    (out / "report.json").write_text(json.dumps(
        {"provenance": provenance, "headline_normalization": HEADLINE,
         "secondary_normalization": SECONDARY, "quick": quick, "wall_time": wall,
         "figures": figures, "runs": results}, indent=2, default=str))
    user = [r for r in results if r["group"] == "user"]
    paper = [r for r in results if r["group"] != "user"]
    title = ("quad_mpc: your scenarios" if user and not paper else
             "quad_mpc reproduction of Islam, Okasha and Idres")
    lines = [f"# {title}", ""]
    if quick:
        lines += ["**Quick mode: every run lasts 10 s, not one period of its trajectory; the "
                  "numbers are a smoke test, not Table 2.**", ""]
    lines += [f"Generated by `reproduce` in {wall:.1f} s wall. {claim_paths(results)}", "",
              "Provenance: " + ", ".join([
                  f"git {provenance['git_revision'][:12]}"
                  + (" (uncommitted changes)" if provenance.get("git_dirty") else ""),
                  f"quad_mpc {provenance['package_version']}",
                  " ".join(f"{k} {v}" for k, v in provenance["packages"].items()),
                  f"configuration hash {provenance['config_hash']}", provenance["date"],
                  f"{provenance['machine']['host']} ({provenance['machine']['arch']}, "
                  f"{provenance['machine']['cpus']} CPUs, Python "
                  f"{provenance['machine']['python']})"]) + ".", "",
              "## Verdicts", "", thresholds_text(), "",
              "| run | path | verdict | reasons | max tilt [deg] | final 3-D error [m] |",
              "|---|---|---|---|---|---|"]
    for r in results:
        v = r["verdict"]
        lines.append(f"| {r['name']} | {r['path']} | {v['level'].upper() if v['level'] == 'lost' else v['level']} "
                     f"| {'; '.join(v['reasons']) or '-'} | {_fmt(v.get('max_tilt_deg'), 1)} "
                     f"| {_fmt(v.get('final_error_m'), 3)} |")
    if any(r["group"] == "table2" for r in results):
        lines += _table2_section(results, quick)
    if "fig2" in figures or any(r["group"] == "fig2" for r in results):
        lines += _sweep_section(results, "fig2", "N", figures.get("fig2"),
                                "Figure 2: step to (3, 2, -5) m vs prediction horizon N",
                                claim_fig2(results))
    if "fig3" in figures or any(r["group"] == "fig3" for r in results):
        lines += _sweep_section(results, "fig3", "disturbance", figures.get("fig3"),
                                "Figure 3: step to (3, 2, -5) m vs input disturbance",
                                claim_fig3(results))
    if user:
        lines += ["", "## Your scenarios", "",
                  f"Normalized RMSE: {HEADLINE_NAME} (headline); {SECONDARY_NAME} after it.", "",
                  "| scenario | verdict | RMSE x [m] | y | z | nRMSE x [%] | y | z | "
                  "range-nRMSE x [%] | y | z |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in user:
            rm = (["-"] * 3 if "tracking" not in r else
                  [_fmt(r["tracking"][ax]["rmse"], 4) for ax in "xyz"])
            lines.append("| " + " | ".join([r["name"], _level(r), *rm, *_cells(r, HEADLINE),
                                            *_cells(r, SECONDARY)]) + " |")
        lines += _run_figures(user)
    failed = [r for r in results if r.get("error")]
    if failed:
        lines += ["", "## Runs that did not complete", ""]
        lines += [f"- {r['name']}: {r['error']}" for r in failed]
    lines += ["", "## Definitions", "", DEFINITIONS]
    if paper:
        lines += [PAPER_ASSUMPTIONS]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _run_figures(rows: list[dict]) -> list[str]:
    lines = ["", "Per run: Fig. 5 (3-D reference vs flown at equal scales; x/y/z vs reference "
             "and the error over time) and Fig. 4 (control inputs, axes scaled to the signal, "
             "bounds drawn or named when off scale).", ""]
    for r in rows:
        f = r.get("figures") or {}
        if f:
            lines.append(f"- {r['name']} ({_level(r)}): " + ", ".join(
                f"[{k}](figures/{v})" for k, v in f.items()))
    return lines


def _table2_section(results: list[dict], quick: bool) -> list[str]:
    t = _table2(results)
    head = "10 s runs (quick mode)" if quick else "Table 2"
    lines = ["", f"## {head}: normalized RMSE per axis [%]", "",
             f"Headline normalization: {HEADLINE_NAME}. The paper does not define its %.", "",
             "| trajectory | disturbance | paper x | paper y | paper z | ours (paper cfg) x | y "
             "| z | ours (fast cfg) x | y | z |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for traj in TRAJECTORIES:
        for dist in (False, True):
            row = [traj, "yes" if dist else "no",
                   *(f"{v:.2f}" for v in PAPER_TABLE2[(traj, dist)])]
            for preset in PRESETS:
                row += _cells(t.get((traj, preset, dist)), HEADLINE)
            lines.append("| " + " | ".join(row) + " |")
    lines += ["", claim_under_5(results, "paper"), claim_ratio(results), "",
              f"Secondary normalization, {SECONDARY_NAME} (n/a for a constant axis such as "
              "the circle's z), and the RMSE in metres:", "",
              "| trajectory | disturbance | paper cfg x | y | z | fast cfg x | y | z | RMSE x/y/z "
              "[m] paper cfg | fast cfg |", "|---|---|---|---|---|---|---|---|---|---|"]
    for traj in TRAJECTORIES:
        for dist in (False, True):
            row, rm = [traj, "yes" if dist else "no"], []
            for preset in PRESETS:
                r = t.get((traj, preset, dist))
                row += _cells(r, SECONDARY)
                rm.append("-" if r is None or "tracking" not in r else
                          "/".join(_fmt(r["tracking"][ax]["rmse"]) for ax in "xyz"))
            lines.append("| " + " | ".join(row + rm) + " |")
    return lines + _run_figures([r for r in results if r["group"] == "table2"])


def _sweep_section(results: list[dict], group: str, key: str, figure: str | None,
                   title: str, claim: str) -> list[str]:
    rows = [r for r in results if r["group"] == group and "tracking" in r]
    lines = ["", f"## {title}", ""]
    if figure:
        lines += [f"![{title}](figures/{figure})", ""]
    lines += [claim, "", f"| {key} | verdict | nRMSE x [%] | y | z | settling x [s] | y | z | "
              "overshoot x [%] | y | z |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = r.get("step") or {}
        lost = _level(r) == "lost"
        step = [_fmt((st.get(ax) or {}).get(k), 2) for k in ("settling_time", "overshoot_pct")
                for ax in "xyz"]
        lines.append("| " + " | ".join(
            [str(r["labels"][key]), _level(r).upper() if lost else _level(r),
             *_cells(r, HEADLINE), *((f"**LOST** {c}" for c in step) if lost else step)])
            + " |")
    return lines


DEFINITIONS = f"""\
- **RMSE** per axis: sqrt(mean((p - r)^2)) over every /quad/state sample of the run (10 ms
  grid), with the reference r evaluated at each state's stamp.
- **Normalized RMSE (headline)**: {HEADLINE_NAME}, per axis, in every table, sentence and
  summary. **Secondary**: {SECONDARY_NAME} (n/a for a constant axis), always named as such.
- **Settling time**: time after which the axis stays within 2 % of the step size of its
  target; **overshoot**: 100 max(0, peak / step - 1) %.
- **Verdicts**: see the thresholds under "Verdicts" (quad_mpc/analysis/verdict.py)."""

PAPER_ASSUMPTIONS = """\
- **Initial state**: at rest on the first point of the trajectory (the paper gives none);
  the step starts at rest at the origin. **Duration**: one period of each trajectory; the
  step runs 20 s.
- **Disturbance**: the paper's [0.1, 0.1, 0.1, 0.1] read as a constant additive bias on
  (u1 [N], u2 [N], u3 [N], u4 [N m]) from t = 0; the Figure 3 sweep uses [d, d, d, d].
- **Paper configuration**: Ts = 0.25 s, N = 30, M = 2, linearized at hover, motor limit 848
  rad/s and its input bounds; the paper gives no weights, ours are in config/paper.yaml.
  **Fast configuration**: config/fast.yaml (Ts = 0.02 s), the project's default.
- **Model**: derived from Newton-Euler (docs/model.md), not the paper's printed equations,
  which have sign errors. The paper also leaves open the cost weights, the estimator, the
  initial state, the run length and its "%", so its numbers are compared in kind."""
