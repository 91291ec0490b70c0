"""PNG figures in the style of the paper (matplotlib, Agg canvas, no pyplot state).

Each function takes plain arrays and an output path, writes one PNG (creating the parent
folder) and returns the path. Altitude is drawn as -z so "up" is up; per-axis plots keep NED z.
Inputs are validated like in quad_mpc.metrics (ConfigError on empty, NaN, wrong shapes).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quad_mpc.metrics import AXES, CHANNELS, as_array, as_time
from quad_sim.errors import ConfigError

__all__ = ["equal_limits", "plot_trajectory_3d", "plot_tracking", "plot_controls",
           "plot_solve_times",
           "plot_sweep"]

DPI = 120
INPUT_LABELS = ("u1 [N]", "u2 [N]", "u3 [N]", "u4 [N m]")


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)  # explicit Agg canvas: works headless and never touches pyplot
    return fig


def _save(fig: Figure, path: str | os.PathLike) -> Path:
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise ConfigError(f"plots are written as PNG; the path must end in .png, got {str(p)!r}")
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, format="png")
    return p


def plot_trajectory_3d(position: Any, reference: Any | None, path: str | os.PathLike, *,
                       title: str | None = None,
                       labels: tuple[str, str] = ("actual", "reference")) -> Path:
    """3-D path vs reference (paper Figure 5); vertical axis is altitude -z [m].

    Parameters
    ----------
    position : array_like, shape (n, 3)
        Flown NED positions [m].
    reference : array_like, shape (m, 3) or None
        Reference NED positions [m] (any number of samples).
    path : path
        Output .png file.
    """
    pos = as_array("position", position, 2, 3)
    ref = None if reference is None else as_array("reference", reference, 2, 3)
    fig = _new_figure(7.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    # The flight first, the reference dashed over it: drawn the other way round, a flight
    # that tracks well hides the reference entirely.
    ax.plot(pos[:, 0], pos[:, 1], -pos[:, 2], color="tab:blue", lw=2.0, alpha=0.8,
            label=labels[0])
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], -ref[:, 2], "--", color="tab:red", lw=1.2,
                label=labels[1])
    ax.scatter([pos[0, 0]], [pos[0, 1]], [-pos[0, 2]], color="k", marker="o", s=20,
               label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("altitude -z [m]")
    ax.legend(loc="upper left")
    pts = pos if ref is None else np.vstack([pos, ref])
    limits, note = equal_limits(pts * np.array([1.0, 1.0, -1.0]))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_title((title + "\n" if title else "") + note, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def equal_limits(points: np.ndarray) -> tuple[list[tuple[float, float]], str]:
    """Axis limits of a 3-D path plot and the sentence that says how it is scaled.

    x and y always share one scale (a circle stays round). Altitude shares it too unless the
    path climbs more than it spans horizontally: autoscaling altitude on its own would turn a
    millimetre ripple into a loop the size of the circle, but one scale for a helix that
    climbs 60 m on a 1 m circle draws a vertical line; then altitude gets its own scale,
    and the title says by how much it is compressed.

    Parameters
    ----------
    points : numpy.ndarray, shape (n, 3)
        x, y, altitude [m].

    Returns
    -------
    limits : list of (float, float)
        (low, high) of x, y and altitude [m].
    note : str
        "equal scales on x, y and altitude" or "equal scales on x and y; altitude 1:k".

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 6.3, 50)
    >>> equal_limits(np.c_[np.cos(t), np.sin(t), 10 * t])[1]
    'equal scales on x and y; altitude compressed 1:32'
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    horizontal = max(float(np.max(hi[:2] - lo[:2])) / 2.0, 1e-3) * 1.05
    vertical = max(float(hi[2] - lo[2]) / 2.0, 1e-3) * 1.05
    if vertical <= horizontal:
        half = [horizontal] * 3
        note = "equal scales on x, y and altitude"
    else:
        half = [horizontal, horizontal, vertical]
        note = (f"equal scales on x and y; altitude compressed 1:{vertical / horizontal:.2g}")
    return [(centre[i] - half[i], centre[i] + half[i]) for i in range(3)], note


def plot_tracking(t: Any, position: Any, reference: Any, path: str | os.PathLike, *,
                  title: str | None = None) -> Path:
    """Per-axis position vs reference (left) and error position - reference (right) vs time.

    Parameters
    ----------
    t : array_like, shape (n,)
        Times [s], strictly increasing.
    position, reference : array_like, shape (n, 3)
        NED positions [m] (z is plotted as NED z, as in the paper's z = -4 m).
    """
    tt = as_time(t)
    pos = as_array("position", position, 2, 3, tt.size)
    ref = as_array("reference", reference, 2, 3, tt.size)
    fig = _new_figure(11.0, 7.5)
    axes = fig.subplots(3, 2, sharex=True)
    for i, name in enumerate(AXES):
        a, b = axes[i, 0], axes[i, 1]
        a.plot(tt, ref[:, i], "--", color="tab:red", label="reference")
        a.plot(tt, pos[:, i], color="tab:blue", label="actual")
        a.set_ylabel(f"{name} [m]" + (" (NED, down)" if name == "z" else ""))
        _plain_axis(a, np.r_[ref[:, i], pos[:, i]])
        b.plot(tt, pos[:, i] - ref[:, i], color="tab:green")
        b.axhline(0.0, color="0.5", lw=0.8)
        b.set_ylabel(f"error {name} [m]")
        a.grid(True, alpha=0.3)
        b.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best")
    axes[2, 0].set_xlabel("t [s]")
    axes[2, 1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


#: The smallest y span [m] of a position panel: a hold at z = -4 m that ripples by 10 um
#: otherwise fills the panel, labelled with an offset (``1e-5-3.9999``).
MIN_POSITION_SPAN = 0.1


def _plain_axis(ax: Any, values: np.ndarray, span: float = MIN_POSITION_SPAN) -> None:
    """Plain tick labels (no offset) over at least ``span`` around the values."""
    lo, hi = float(np.min(values)), float(np.max(values))
    if hi - lo < span:
        mid = (lo + hi) / 2.0
        ax.set_ylim(mid - span / 2.0, mid + span / 2.0)
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")


def plot_controls(t: Any, u: Any, lower: Any, upper: Any, path: str | os.PathLike, *,
                  title: str | None = None, show_norm: bool = True) -> Path:
    """Inputs u1..u4 (zero-order hold) with their bounds vs time, plus ||u|| (paper Figure 4).

    Parameters
    ----------
    t : array_like, shape (n,)
        Times [s], strictly increasing.
    u : array_like, shape (n, 4)
        Inputs (N, N, N, N m).
    lower, upper : array_like, shape (4,)
        Bounds (dashed lines; infinite ones are not drawn).
    show_norm : bool
        Add a fifth panel with u_norm = ||u||_2 (:func:`quad_mpc.metrics.control_norm`:
        mixed units, N and N m, as in the paper's figure).
    """
    tt = as_time(t)
    uu = as_array("u", u, 2, 4, tt.size)
    lo = as_array("lower", lower, 1, allow_nonfinite=True)
    hi = as_array("upper", upper, 1, allow_nonfinite=True)
    if lo.shape != (4,) or hi.shape != (4,):
        raise ConfigError(f"lower and upper must have shape (4,), got {lo.shape}, {hi.shape}")
    rows = 5 if show_norm else 4
    fig = _new_figure(9.0, 1.9 * rows + 0.6)
    axes = fig.subplots(rows, 1, sharex=True)
    for j in range(4):
        ax = axes[j]
        ax.step(tt, uu[:, j], where="post", color="tab:blue", label=CHANNELS[j])
        _mark_bounds(ax, uu[:, j], lo[j], hi[j], INPUT_LABELS[j].split("[")[1].rstrip("]"))
        ax.set_ylabel(INPUT_LABELS[j])
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    if show_norm:
        axes[4].step(tt, np.linalg.norm(uu, axis=1), where="post", color="tab:purple")
        axes[4].set_ylabel("u_norm [N, N m]")
        axes[4].set_title("u_norm = sqrt(u1² + u2² + u3² + u4²) (mixed units, as in the "
                          "paper)", fontsize=8, loc="left")
        axes[4].grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def _mark_bounds(ax: Any, values: np.ndarray, lower: float, upper: float, unit: str) -> None:
    """Scale ``ax`` to the signal (plus a margin), draw the bounds that fall in that view and
    name those outside it, so that a command far from its bounds is not a flat line."""
    vmin, vmax = float(np.min(values)), float(np.max(values))
    span = max(vmax - vmin, 1e-3 * max(abs(vmin), abs(vmax), 1e-3))
    y0, y1 = vmin - 0.15 * span, vmax + 0.15 * span
    outside = []
    for b, name in ((lower, "lower"), (upper, "upper")):
        if not np.isfinite(b):
            continue
        if y0 - 0.5 * span <= b <= y1 + 0.5 * span:   # near the signal: include and draw it
            y0, y1 = min(y0, b - 0.05 * span), max(y1, b + 0.05 * span)
            ax.axhline(b, ls="--", color="tab:red", lw=1.0, label=f"{name} bound {b:.4g}")
        else:
            outside.append(f"{name} bound {b:.4g} {unit} ({'below' if b < y0 else 'above'})")
    ax.set_ylim(y0, y1)
    if outside:
        ax.text(0.01, 0.95, "; ".join(outside) + " - off scale", transform=ax.transAxes,
                fontsize=8, va="top", color="tab:red")


def plot_solve_times(solve_times: Any, path: str | os.PathLike, *, budget: float | None = None,
                     bins: int = 50, title: str | None = None) -> Path:
    """Histogram of solve times [ms] with the median, p99 and an optional budget line.

    Parameters
    ----------
    solve_times : array_like, shape (n,)
        Solve times [s].
    budget : float, optional
        Time budget [s] (e.g. the control period) drawn as a vertical line.
    bins : int
        Number of histogram bins.
    """
    st = as_array("solve_times", solve_times, 1) * 1e3
    if not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ConfigError(f"bins must be a positive integer, got {bins!r}")
    fig = _new_figure(7.0, 4.5)
    ax = fig.add_subplot()
    ax.hist(st, bins=int(bins), color="tab:blue", alpha=0.8)
    p50, p99 = np.percentile(st, [50, 99])
    ax.axvline(p50, color="k", ls="-", lw=1.2, label=f"p50 {p50:.3g} ms")
    ax.axvline(p99, color="tab:orange", ls="--", lw=1.2, label=f"p99 {p99:.3g} ms")
    if budget is not None:
        b = float(budget) * 1e3
        if not np.isfinite(b) or b <= 0.0:
            raise ConfigError(f"budget must be a positive time [s], got {budget!r}")
        ax.axvline(b, color="tab:red", ls=":", lw=1.5, label=f"budget {b:.3g} ms")
    ax.set_xlabel("solve time [ms]")
    ax.set_ylabel("count")
    ax.legend(loc="best")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def _series(name: str, values: Any, n: int) -> np.ndarray:
    # None marks "n/a" (e.g. never settled) and becomes a gap in the line.
    vals = [np.nan if v is None else v for v in values] if not isinstance(values, np.ndarray) \
        else values
    return as_array(name, vals, 1, n=n, allow_nonfinite=True)


def plot_sweep(x: Any, series: Mapping[str, Any], path: str | os.PathLike, *, xlabel: str,
               ylabel: str = "", title: str | None = None, logx: bool = False,
               lost: Any = None, reference_lines: Mapping[str, Any] | None = None) -> Path:
    """Metric(s) vs a swept parameter (paper Figures 2 and 3).

    Parameters
    ----------
    x : array_like, shape (m,)
        Swept parameter values (e.g. horizon N, disturbance magnitude).
    series : mapping
        Either ``{label: y (m,)}`` (one panel, e.g. ``{"x": [...], "y": [...], "z": [...]}``)
        or ``{panel_ylabel: {label: y (m,)}}`` (one panel per entry, stacked, e.g. settling
        time and overshoot as in Figure 2). None or NaN entries are drawn as gaps.
    xlabel, ylabel : str
        Axis labels (``ylabel`` is used for the single-panel form).
    logx : bool
        Logarithmic x axis.
    lost : array_like of bool, shape (m,), optional
        Runs classified lost: left out of the lines and of the axis scaling, and marked by a
        red "lost" cross at the bottom of each panel.
    reference_lines : mapping, optional
        ``{label: value}`` (first panel) or ``{panel: {label: value}}``: horizontal dashed
        lines, e.g. the paper's values; a label equal to a series label shares its colour.
    """
    xx = as_array("x", x, 1)
    if not isinstance(series, Mapping) or not series:
        raise ConfigError("series must be a non-empty mapping label -> values "
                          "(or panel -> {label: values})")
    nested = all(isinstance(v, Mapping) for v in series.values())
    panels = dict(series) if nested else {ylabel: series}
    lost_mask = (np.zeros(xx.size, bool) if lost is None
                 else np.asarray(lost, dtype=bool).reshape(-1))
    if lost_mask.size != xx.size:
        raise ConfigError(f"lost must have one flag per x value ({xx.size}), got "
                          f"{lost_mask.size}")
    refs: dict[str, Any] = {}
    if reference_lines:
        nested_refs = all(isinstance(v, Mapping) for v in reference_lines.values())
        refs = dict(reference_lines) if nested_refs else {next(iter(panels)): reference_lines}
    fig = _new_figure(7.5, 3.2 * len(panels) + 0.8)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    markers = "osd^v<>"
    for ax, (plabel, lines) in zip(axes, panels.items()):
        if not isinstance(lines, Mapping) or not lines:
            raise ConfigError(f"panel {plabel!r} must map labels to value arrays")
        colours = {}
        for k, (label, vals) in enumerate(lines.items()):
            yv = _series(f"series[{label!r}]", vals, xx.size).copy()
            yv[lost_mask] = np.nan          # lost runs never set the scale
            (line,) = ax.plot(xx, yv, marker=markers[k % len(markers)], label=str(label))
            colours[str(label)] = line.get_color()
        for label, value in (refs.get(plabel) or {}).items():
            ax.axhline(float(value), ls="--", lw=1.2, color=colours.get(str(label), "0.3"),
                       label=f"paper {label}: {float(value):g}")
        if np.any(lost_mask):
            ax.autoscale_view()
            bottom = ax.get_ylim()[0]
            ax.plot(xx[lost_mask], np.full(int(lost_mask.sum()), bottom), "x", color="red",
                    ms=10, mew=2.5, clip_on=False, label="lost run (value off scale)")
        ax.set_ylabel(str(plabel))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        if logx:
            ax.set_xscale("log")
    axes[-1].set_xlabel(xlabel)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)
