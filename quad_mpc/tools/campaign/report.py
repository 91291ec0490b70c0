"""The campaign report: report.md + figures/ from the results table.

- distributions: the empirical CDF of the headline nRMSE per axis, one line per grid point;
- failure rate per grid point with its 95 % Wilson score interval (``scipy.stats.binomtest``:
  Wilson keeps a useful width at 0 or n failures, where the Wald interval collapses to 0);
- sensitivity: Spearman rank correlation (``scipy.stats.spearmanr``) of each metric with
  each varied numeric parameter, within each grid point (the grid axes are compared across
  points by the failure table instead);
- the worst runs, each with the commands that run it again alone.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa

__all__ = ["EXACT_UP_TO", "SENSITIVITY_METRICS", "failure_interval", "log_axis",
           "rank_correlation", "sensitivity", "write_report"]

#: Metrics whose sensitivity to the parameters is reported.
SENSITIVITY_METRICS = ("nrmse_x", "nrmse_y", "nrmse_z", "max_tilt_deg")
CONFIDENCE = 0.95


def failure_interval(failures: int, n: int, confidence: float = CONFIDENCE
                     ) -> tuple[float, float, float]:
    """(rate, low, high) of ``failures`` in ``n`` runs, Wilson score interval."""
    from scipy.stats import binomtest

    if n == 0:
        return math.nan, 0.0, 1.0
    ci = binomtest(failures, n).proportion_ci(confidence_level=confidence, method="wilson")
    return failures / n, float(ci.low), float(ci.high)


def _scalar_params(table: pa.Table) -> dict[str, np.ndarray]:
    """Numeric parameter columns; a JSON list column whose entries repeat one value (a
    ``repeat`` draw) counts as that value, one with distinct entries gives one column each."""
    out = {}
    for name in table.column_names:
        if not name.startswith("param."):
            continue
        col = table.column(name).to_pylist()
        if pa.types.is_floating(table.schema.field(name).type) or pa.types.is_integer(
                table.schema.field(name).type):
            out[name[6:]] = np.array(col, float)
            continue
        try:
            vals = [json.loads(v) for v in col]
        except (TypeError, ValueError):
            continue
        if vals and all(isinstance(v, list) and v and all(isinstance(x, (int, float))
                                                           for x in v) for v in vals):
            arr = np.array([v for v in vals], dtype=object)
            if all(len(set(v)) == 1 for v in vals):
                out[name[6:]] = np.array([v[0] for v in vals], float)
            elif len({len(v) for v in vals}) == 1:
                for i in range(len(vals[0])):
                    out[f"{name[6:]}.{i}"] = np.array([v[i] for v in arr], float)
    return out


def sensitivity(table: pa.Table, metrics: Sequence[str] = SENSITIVITY_METRICS
                ) -> list[dict[str, Any]]:
    """Spearman rho of each metric with each parameter that varies within a grid point.

    Returns
    -------
    list of dict
        ``{"grid_index", "param", "metric", "rho", "p", "n"}``; runs with an error or a
        missing metric are left out of that pair.
    """
    from scipy.stats import spearmanr

    params = _scalar_params(table)
    grid = np.array(table.column("grid_index").to_pylist())
    errors = np.array([bool(e) for e in table.column("error").to_pylist()])
    rows = []
    for g in sorted(set(grid.tolist())):
        sel = (grid == g) & ~errors
        for pname, pvals in params.items():
            x = pvals[sel]
            if np.unique(x[np.isfinite(x)]).size < 2:
                continue
            for m in metrics:
                y = np.array(table.column(m).to_pylist(), dtype=float)[sel]
                ok = np.isfinite(x) & np.isfinite(y)
                if ok.sum() < 3 or np.unique(y[ok]).size < 2:
                    continue
                rho, p = rank_correlation(x[ok], y[ok])
                rows.append({"grid_index": int(g), "param": pname, "metric": m,
                             "rho": rho, "p": p, "n": int(ok.sum())})
    return rows


#: Up to this many runs the p-value of a rank correlation is exact (every permutation, at most
#: 8! = 40,320); above it the t approximation ``spearmanr`` gives is close enough.
EXACT_UP_TO = 8


def rank_correlation(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Spearman's rho of ``x`` and ``y`` and its two-sided p-value.

    The p-value is exact for at most :data:`EXACT_UP_TO` pairs: the share of the n!
    orderings of ``y``'s ranks whose rho is at least as far from 0 (at most 40,320 orderings,
    one matrix product); the t approximation of ``spearmanr`` gives p = 0 for a perfect
    ranking of 3 runs, where 2 of the 6 orderings are as extreme (p = 1/3). Own code rather
    than ``scipy.stats.permutation_test``, which took seconds at n = 5 and ran out of memory
    at n = 7 enumerating the same orderings.

    Parameters
    ----------
    x, y : numpy.ndarray, shape (n,)
        Paired finite samples, n >= 3, neither constant.

    Returns
    -------
    rho : float
        In [-1, 1].
    p : float
        Two-sided p-value of no rank correlation, in (0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> rho, p = rank_correlation(np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.5, 0.9]))
    >>> round(rho, 3), round(p, 3)
    (1.0, 0.333)
    """
    import itertools

    from scipy.stats import rankdata, spearmanr

    result = spearmanr(x, y)
    rho = float(result.statistic)
    if x.size > EXACT_UP_TO:
        return rho, float(result.pvalue)
    rx, ry = rankdata(x) - (x.size + 1) / 2.0, rankdata(y) - (x.size + 1) / 2.0
    orders = np.array(list(itertools.permutations(range(x.size))), dtype=np.intp)
    rhos = ry[orders] @ rx / (np.linalg.norm(rx) * np.linalg.norm(ry))
    return rho, float(np.mean(np.abs(rhos) >= abs(rho) - 1e-12))


def _no_sensitivity(table: pa.Table, campaign: Any) -> str:
    """Why the sensitivity table is empty, naming the campaign's random parameters."""
    random_paths = sorted(getattr(campaign, "random", {}) or {})
    if not random_paths:
        return ("No random parameters: nothing varies within a grid point (the grid axes are "
                "compared by the failure table).")
    grid = np.array(table.column("grid_index").to_pylist())
    errors = np.array([bool(e) for e in table.column("error").to_pylist()])
    largest = max((int(((grid == g) & ~errors).sum()) for g in set(grid.tolist())), default=0)
    if largest < 3:
        return (f"Random parameters: {', '.join(random_paths)}; a rank correlation needs at "
                f"least 3 finished runs of one grid point, and the most any grid point has is "
                f"{largest} (raise `samples`).")
    return (f"Random parameters: {', '.join(random_paths)}; within each grid point either "
            "they or every metric took one value only, so there is no ranking to correlate.")


def _grid_labels(table: pa.Table, grid_paths: Sequence[str]) -> dict[int, str]:
    labels: dict[int, str] = {}
    rows = table.select(["grid_index"] + [f"param.{p}" for p in grid_paths]).to_pylist()
    for row in rows:
        g = row["grid_index"]
        if g not in labels:
            # The last path part names the axis well enough (the table has the full paths).
            parts = [f"{p.rsplit('.', 1)[-1]}={_short(row[f'param.{p}'])}" for p in grid_paths]
            labels[g] = ", ".join(parts) or "all runs"
    return labels


def _short(v: Any) -> str:
    s = v if isinstance(v, str) else json.dumps(v)
    return s if len(s) <= 48 else s[:45] + "..."


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


def _cdf_figure(table: pa.Table, labels: dict[int, str], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = cdf_figure(table, labels)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cdf_figure(table: pa.Table, labels: dict[int, str]) -> Any:
    """The empirical CDF of nRMSE per axis, one line per grid point (a matplotlib Figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.array(table.column("grid_index").to_pylist())
    verdict = np.array(table.column("verdict").to_pylist())
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, a in zip(axes, "xyz"):
        vals = np.array(table.column(f"nrmse_{a}").to_pylist(), dtype=float)
        for g, label in labels.items():
            # Lost runs stay in the CDF's denominator (the curve ends below 1 by their share)
            # but out of the x range: a flipped vehicle's RMSE would squash the rest.
            sel = grid == g
            keep = np.sort(vals[sel & (verdict != "lost") & np.isfinite(vals)])
            if keep.size:
                # From 0 at the first value: one run is a visible step, not a lone point.
                frac = np.arange(0, keep.size + 1) / max(sel.sum(), 1)
                ax.step(np.r_[keep[0], keep], frac, where="post", label=label,
                        marker="." if keep.size < 20 else None)
        finite = vals[np.isfinite(vals)]
        if finite.size and np.all(finite > 0):
            log_axis(ax, finite)  # configurations differ by factors, not by offsets
        ax.set_xlabel(f"nRMSE {a} [% of RMS(reference)]")
        ax.set_title(f"{a}")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("fraction of runs (lost: gap below 1)")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=7, loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.06 * ((len(names) + 1) // 2), 1, 1))
    return fig


def log_axis(ax: Any, values: np.ndarray, max_labels: int = 6) -> None:
    """A logarithmic x axis over ``values`` with at most ``max_labels`` tick labels, plain
    numbers (``0.5``, ``2``), none overlapping at any spread of the values.

    matplotlib's default log axis labels minor ticks when the data span less than a decade
    (``2x10^0``, ``3x10^0``, ...), which overlap in a narrow panel; over many decades its
    major labels crowd too. Here the candidates are 1-2-5 per decade, thinned to every k-th.
    """
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    lo, hi = float(np.min(values)), float(np.max(values))
    if hi <= lo * 1.05:     # one value (or nearly): a window of a factor 2 around it
        lo, hi = lo / 1.4, hi * 1.4
    ax.set_xscale("log")
    ax.set_xlim(lo / 1.1, hi * 1.1)
    decades = range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
    ticks = [m * 10.0 ** d for d in decades for m in (1, 2, 5)
             if lo / 1.1 <= m * 10.0 ** d <= hi * 1.1]
    if len(ticks) > max_labels:     # wide spread: decades only, then every k-th of them
        ticks = [t for t in ticks if math.isclose(10 ** round(math.log10(t)), t)]
        ticks = ticks[::math.ceil(len(ticks) / max_labels)]
    if not ticks:                   # within one 1-2-5 gap: its two ends
        ticks = [float(f"{lo:.2g}"), float(f"{hi:.2g}")]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _failure_figure(rates: list[tuple[str, float, float, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(rates) + 2), 3.6))
    x = np.arange(len(rates))
    r = np.array([v[1] for v in rates])
    lo = np.array([v[2] for v in rates])
    hi = np.array([v[3] for v in rates])
    ax.bar(x, r * 100, color="tab:red", alpha=0.6)
    ax.errorbar(x, r * 100, yerr=[(r - lo) * 100, (hi - r) * 100], fmt="none", color="k",
                capsize=4)
    ax.set_xticks(x, [v[0] for v in rates], rotation=20, ha="right", fontsize=7)
    ax.set_ylabel("failure rate [%] (95 % Wilson)")
    ax.set_ylim(0, 100)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(out: Path, table: pa.Table, campaign: Any, command: str,
                 worst: list[dict[str, Any]], provenance: dict[str, Any], total: int,
                 wall_time: float) -> Path:
    """Write ``out/report.md`` (+ figures) and return its path.

    Parameters
    ----------
    command : str
        The command that ran the campaign (printed at the top).
    worst : list of dict
        The worst runs: their table row plus ``commands`` (list of str).
    total : int
        Runs in the campaign (the table may hold fewer after an interruption).
    """
    figs = out / "figures"
    run_time = sum(v or 0.0 for v in table.column("wall_time").to_pylist())
    grid_paths = list(campaign.grid)
    labels = _grid_labels(table, grid_paths)
    lines = [f"# Campaign {campaign.name}", ""]
    if campaign.description:
        lines += [campaign.description.strip(), ""]
    lines += [f"Command: `{command}`", "",
              f"{table.num_rows} of {total} runs finished"
              + ("" if table.num_rows == total else " (the campaign was interrupted: rerun the "
                 "command to finish it)") + f"; wall time of this invocation {wall_time:.1f} s "
              f"(sum of the runs' wall times {run_time:.1f} s). "
              f"Failure = verdict in {campaign.failure}. Git revision "
              f"{provenance.get('git_revision')} (dirty: {provenance.get('git_dirty')}).", ""]
    grid = np.array(table.column("grid_index").to_pylist())
    failed = np.array(table.column("failed").to_pylist(), dtype=bool)
    verdicts = np.array(table.column("verdict").to_pylist())
    lines += ["## Failure rate (95 % Wilson score interval)", "",
              "| grid point | runs | ok | degraded | lost | failure rate | 95 % interval "
              "| median nRMSE x / y / z [%] |", "|---|---|---|---|---|---|---|---|"]
    rates = []
    for g, label in labels.items():
        sel = grid == g
        n, k = int(sel.sum()), int(failed[sel].sum())
        rate, lo, hi = failure_interval(k, n)
        rates.append((label, rate, lo, hi))
        med = []
        for a in "xyz":
            v = np.array(table.column(f"nrmse_{a}").to_pylist(), dtype=float)[
                sel & (verdicts != "lost")]
            med.append(_fmt(float(np.median(v[np.isfinite(v)]))) if np.isfinite(v).any()
                       else "-")
        counts = [int((verdicts[sel] == lv).sum()) for lv in ("ok", "degraded", "lost")]
        lines.append(f"| {label} | {n} | {counts[0]} | {counts[1]} | {counts[2]} | "
                     f"{rate * 100:.1f} % | {lo * 100:.1f} - {hi * 100:.1f} % | "
                     f"{' / '.join(med)} |")
    n_all, k_all = len(failed), int(failed.sum())
    rate, lo, hi = failure_interval(k_all, n_all)
    lines += ["", f"All runs: {k_all} of {n_all} failed, {rate * 100:.1f} % "
              f"(95 % Wilson interval {lo * 100:.1f} - {hi * 100:.1f} %).", ""]
    if table.num_rows:
        _cdf_figure(table, labels, figs / "cdf_nrmse.png")
        _failure_figure(rates, figs / "failure_rate.png")
        lines += ["## Distributions", "", "![CDF of nRMSE per axis](figures/cdf_nrmse.png)", "",
                  "Empirical CDF of RMSE / RMS(reference) per axis, one line per grid point; "
                  "lost runs are the gap below 1.", "",
                  "![failure rate](figures/failure_rate.png)", ""]
    sens = sensitivity(table)
    lines += ["## Sensitivity (Spearman rank correlation)", ""]
    if sens:
        lines += ["| grid point | parameter | metric | rho | p | n |", "|---|---|---|---|---|---|"]
        for s in sorted(sens, key=lambda s: (s["grid_index"], -abs(s["rho"]))):
            lines.append(f"| {labels.get(s['grid_index'], s['grid_index'])} | {s['param']} | "
                         f"{s['metric']} | {s['rho']:+.2f} | {s['p']:.2g} | {s['n']} |")
        lines += ["", f"p: two-sided, exact (every permutation) up to {EXACT_UP_TO} runs, "
                  "else the t approximation; with few runs even a perfect ranking is weak "
                  "evidence (3 runs: p >= 0.33)."]
    else:
        lines.append(_no_sensitivity(table, campaign))
    lines += ["", f"## Worst {len(worst)} runs", "",
              "Ranked failures first, then by the largest nRMSE of the three axes.", ""]
    for w in worst:
        params = {k[6:]: w[k] for k in w if k.startswith("param.")}
        lines += [f"- **{w['run_id']}** ({w['verdict']}{', ' + w['error'] if w['error'] else ''}"
                  f"): nRMSE x / y / z = {_fmt(w['nrmse_x'])} / {_fmt(w['nrmse_y'])} / "
                  f"{_fmt(w['nrmse_z'])} %, max tilt {_fmt(w['max_tilt_deg'])} deg; "
                  f"parameters {json.dumps(params)}"
                  + (f"; {w['reasons']}" if w['reasons'] else "")]
        lines += [f"  - `{c}`" for c in w["commands"]]
    lines += ["", "## Provenance", "", "```json",
              json.dumps(provenance, indent=2, default=str), "```", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
