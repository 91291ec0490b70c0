"""``reproduce --envelope``: how fast a circle each controller model tracks.

The grid: the radius-2 m circle of ``config/scenarios/envelope.yaml`` at omega in
:data:`OMEGAS` rad/s, on the nominal plant and on a mismatched one (:data:`PLANTS`: mass x 1.25,
inertia x 1.3), for each controller model (:data:`MODELS`): ``hover`` with the project's default
configuration (``config/fast.yaml``, the paper's single hover linearization plus the heading
frame), ``ltv`` and ``nmpc`` with ``config/envelope.yaml``. Each cell flies three periods from
rest in process (:func:`quad_mpc.closed_loop.run`, lockstep, deterministic solver limits) and is
judged on the last period:

``lost``         :func:`quad_mpc.analysis.verdict.classify` says lost (flipped, 10 m away, ...);
``tracked``      the horizontal error stayed <= :data:`TRACKED_M` over the whole last period;
``not tracked``  otherwise.

Outputs in the output directory: ``envelope.md`` (the table, each cell with its verdict, and
the LTV / NMPC error ratios against :data:`RATIO_TARGET`), ``envelope.csv`` and
``envelope.json`` (every figure of every cell) and ``figures/envelope.png`` (error against
omega per controller, nominal and mismatched).
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

__all__ = ["Cell", "MODELS", "OMEGAS", "PERIODS", "PLANTS", "RATIO_TARGET", "TRACKED_M",
           "cell_scenario", "cells", "run_cell", "run_envelope", "write_outputs"]

#: Angular rates of the circle [rad/s].
OMEGAS = (1.0, 1.5, 2.0, 2.5, 3.0)
#: Plants: the mismatch factors of the true vehicle.
PLANTS = {"nominal": {}, "mismatched": {"mass": 1.25, "inertia": 1.3}}
#: Controller models and the preset each flies with.
MODELS = {"hover": "fast", "ltv": "envelope", "nmpc": "envelope"}
#: Largest horizontal error over the last period of a tracked cell [m].
TRACKED_M = 0.1
#: Largest LTV / NMPC ratio of the RMS horizontal errors on a cell.
RATIO_TARGET = 1.2
#: Periods flown; the last one is evaluated.
PERIODS = 3


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    model: str
    omega: float
    plant: str

    @property
    def name(self) -> str:
        return f"envelope_{self.model}_{self.plant}_w{self.omega:g}"


def cells(models: Iterable[str] = MODELS, omegas: Iterable[float] = OMEGAS,
          plants: Iterable[str] = PLANTS) -> list[Cell]:
    """The grid, slowest model first (NMPC), so that a pool finishes its long runs early."""
    order = {"nmpc": 0, "ltv": 1, "hover": 2}
    grid = [Cell(m, float(w), p) for m in models for p in plants for w in omegas]
    return sorted(grid, key=lambda c: (order.get(c.model, 3), -c.omega))


def cell_scenario(cell: Cell, periods: float = PERIODS) -> Any:
    """The scenario of ``cell``: ``config/scenarios/envelope.yaml`` at its omega, plant and
    controller model, ``periods`` periods long.

    Raises
    ------
    ConfigError
        Unknown model or plant name.
    """
    from quad_mpc.mpc.models import check_model
    from quad_mpc.scenario import Scenario
    from quad_sim.errors import ConfigError

    check_model(cell.model)
    if cell.model not in MODELS:
        raise ConfigError(f"envelope model must be one of {list(MODELS)}, got {cell.model!r}")
    if cell.plant not in PLANTS:
        raise ConfigError(f"envelope plant must be one of {list(PLANTS)}, got {cell.plant!r}")
    m = Scenario.load("envelope").to_mapping()
    m["name"] = cell.name
    m["controller"] = {"preset": MODELS[cell.model], "mpc": {"model": cell.model}}
    m["trajectory"]["omega"] = cell.omega
    m["duration"] = periods * 2.0 * math.pi / cell.omega
    m["plant"]["mismatch"] = dict(PLANTS[cell.plant])
    m["description"] = (f"radius-2 m circle at {cell.omega:g} rad/s, {cell.plant} plant, "
                        f"mpc.model {cell.model}")
    return Scenario.from_mapping(m)


def run_cell(cell: Cell, periods: float = PERIODS) -> dict[str, Any]:
    """Fly ``cell`` in process; its record (errors in m, angles in deg, times in s)."""
    from quad_mpc import closed_loop
    from quad_mpc.analysis.verdict import classify

    s = cell_scenario(cell, periods)
    rec: dict[str, Any] = {**asdict(cell), "name": cell.name, "duration": s.duration,
                           "error": ""}
    start = time.perf_counter()
    try:
        run = closed_loop.run(s)
    except Exception as exc:  # noqa: BLE001 - a crashed cell is a lost cell, with its reason
        rec.update(verdict="lost", reasons=[f"{type(exc).__name__}: {exc}"],
                   error=f"{type(exc).__name__}: {exc}", wall_time=time.perf_counter() - start)
        return rec
    rec["wall_time"] = time.perf_counter() - start
    judged = classify(run)
    t, x = run.t, run.states
    period = 2.0 * math.pi / cell.omega
    last = t >= t[-1] - period - 1e-9
    ref = s.build_trajectory().sample_many(t)
    err = np.linalg.norm(x[:, 0:2] - ref.position[:, 0:2], axis=1)
    tilt = np.degrees(np.arccos(np.clip(np.cos(x[:, 6]) * np.cos(x[:, 7]), -1.0, 1.0)))
    st = run.status
    solve = np.asarray(st.solve_time, dtype=float)
    finite = bool(np.isfinite(err[last]).all())
    rec.update(
        rms_xy=float(np.sqrt(np.mean(err[last] ** 2))) if finite else None,
        max_xy=float(err[last].max()) if finite else None,
        max_tilt_deg=float(np.nanmax(tilt[last])) if finite else None,
        max_yaw_deg=float(np.degrees(np.nanmax(np.abs(x[last, 8])))) if finite else None,
        steps=int(solve.size), fallback_steps=int(np.sum(st.fallback)),
        solve_p50=float(np.percentile(solve, 50)) if solve.size else None,
        solve_p99=float(np.percentile(solve, 99)) if solve.size else None,
        error=run.error, reasons=list(judged.reasons))
    if judged.level == "lost" or run.error or not finite:
        rec["verdict"] = "lost"
    elif rec["max_xy"] <= TRACKED_M:
        rec["verdict"] = "tracked"
    else:
        rec["verdict"] = "not tracked"
    return rec


def _worker(args: tuple[Cell, float]) -> dict[str, Any]:
    return run_cell(*args)


def run_envelope(grid: list[Cell], jobs: int = 1, periods: float = PERIODS,
                 progress: Callable[[dict], None] | None = None) -> list[dict[str, Any]]:
    """Fly every cell of ``grid`` on ``jobs`` processes; the records in grid order.

    The workers are spawned with one BLAS thread each (``OPENBLAS_NUM_THREADS=1`` unless set):
    OpenBLAS threads on the small matrices of one step only contend with the other workers.
    """
    for c in grid:                     # a bad name fails here, once, before any run
        cell_scenario(c, periods)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    results: dict[Cell, dict] = {}
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(grid))), mp_context=ctx) as pool:
        futures = {pool.submit(_worker, (c, periods)): c for c in grid}
        from concurrent.futures import as_completed

        for fut in as_completed(futures):
            rec = fut.result()
            results[futures[fut]] = rec
            if progress:
                progress(rec)
    return [results[c] for c in grid]


# ---------------------------------------------------------------------------- outputs
def _fmt(rec: dict | None) -> str:
    if rec is None:
        return "-"
    if rec["verdict"] == "lost":
        return "**lost**"
    mark = "tracked" if rec["verdict"] == "tracked" else "**not tracked**"
    return f"{rec['rms_xy'] * 1e3:.1f} / {rec['max_xy'] * 1e3:.1f} mm, {mark}"


def _lookup(results: list[dict]) -> dict[tuple[str, str, float], dict]:
    return {(r["model"], r["plant"], float(r["omega"])): r for r in results}


def ratios(results: list[dict]) -> dict[tuple[str, float], float | None]:
    """LTV / NMPC ratio of the RMS horizontal errors per (plant, omega) (None unless both
    cells were tracked or not tracked, i.e. not lost)."""
    by = _lookup(results)
    out = {}
    for (model, plant, omega), r in by.items():
        if model != "ltv":
            continue
        n = by.get(("nmpc", plant, omega))
        ok = n is not None and "lost" not in (r["verdict"], n["verdict"]) and n["rms_xy"]
        out[(plant, omega)] = r["rms_xy"] / n["rms_xy"] if ok else None
    return out


def table_markdown(results: list[dict], command: str) -> str:
    """The envelope table (markdown): RMS / max horizontal error over the last period and the
    verdict of each cell, the LTV / NMPC ratios and the step times of the solvers."""
    by = _lookup(results)
    omegas = sorted({float(r["omega"]) for r in results})
    models = [m for m in MODELS if any(r["model"] == m for r in results)]
    plants = [p for p in PLANTS if any(r["plant"] == p for r in results)]
    periods = sorted({round(r["duration"] * r["omega"] / (2.0 * math.pi), 3) for r in results})
    lines = [f"Radius-2 m circle, {'/'.join(f'{p:g}' for p in periods)} periods from rest, "
             f"error over the last period (RMS / "
             f"max of the horizontal error); tracked = max <= {TRACKED_M * 1e3:.0f} mm. "
             f"Measured with `{command}`.", "",
             "| controller | plant | " + " | ".join(f"{w:g} rad/s" for w in omegas) + " |",
             "|---|---|" + "---|" * len(omegas)]
    for m in models:
        for p in plants:
            lines.append(f"| {m} | {p} | " + " | ".join(
                _fmt(by.get((m, p, w))) for w in omegas) + " |")
    rat = ratios(results)
    if any(v is not None for v in rat.values()):
        lines += ["", f"LTV / NMPC ratio of the RMS errors (target <= {RATIO_TARGET:g}):", "",
                  "| plant | " + " | ".join(f"{w:g} rad/s" for w in omegas) + " |",
                  "|---|" + "---|" * len(omegas)]
        for p in plants:
            cells_ = []
            for w in omegas:
                v = rat.get((p, w))
                cells_.append("-" if v is None else
                              f"{v:.2f}" + ("" if v <= RATIO_TARGET else " **over**"))
            lines.append(f"| {p} | " + " | ".join(cells_) + " |")
    lines += ["", "Fallback steps and lost cells per controller (speed: bench/bench_envelope.py):",
              "", "| controller | steps | fallback steps | lost cells |", "|---|---|---|---|"]
    for m in models:
        rs = [r for r in results if r["model"] == m]
        lines.append(f"| {m} | {sum(r.get('steps', 0) for r in rs)} | "
                     f"{sum(r.get('fallback_steps', 0) for r in rs)} | "
                     f"{sum(r['verdict'] == 'lost' for r in rs)} |")
    lines.append("")
    return "\n".join(lines)


def plot_envelope(results: list[dict], path: Path) -> Path:
    """Error against omega per controller, one panel per plant; lost cells as red crosses."""
    from quad_mpc.plots import _new_figure, _save

    plants = [p for p in PLANTS if any(r["plant"] == p for r in results)]
    fig = _new_figure(7.5, 3.0 * len(plants) + 0.8)
    axes = np.atleast_1d(fig.subplots(len(plants), 1, sharex=True))
    for ax, plant in zip(axes, plants):
        lost_w: list[float] = []
        for k, model in enumerate(m for m in MODELS if any(r["model"] == m for r in results)):
            rs = sorted((r for r in results if r["model"] == model and r["plant"] == plant),
                        key=lambda r: r["omega"])
            w = [r["omega"] for r in rs]
            y = [r["rms_xy"] if r["verdict"] != "lost" else np.nan for r in rs]
            ax.plot(w, y, marker="osd"[k % 3], label=f"{model} (RMS)")
            lost_w += [r["omega"] for r in rs if r["verdict"] == "lost"]
        ax.axhline(TRACKED_M, ls="--", color="0.3", lw=1.2, label=f"{TRACKED_M:g} m")
        ax.set_yscale("log")
        if lost_w:
            bottom = ax.get_ylim()[0]
            ax.plot(lost_w, [bottom] * len(lost_w), "x", color="red", ms=10, mew=2.5,
                    clip_on=False, label="lost")
        ax.set_ylabel(f"{plant}: xy error [m]")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("omega [rad/s] (radius 2 m)")
    fig.suptitle("Tracking error over the last period")
    fig.tight_layout()
    return _save(fig, path)


def write_outputs(out: Path, results: list[dict], command: str) -> dict[str, Path]:
    """envelope.md, envelope.csv, envelope.json and figures/envelope.png in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / "envelope.md", "csv": out / "envelope.csv",
             "json": out / "envelope.json", "png": out / "figures" / "envelope.png"}
    paths["md"].write_text("# Flight envelope\n\n" + table_markdown(results, command))
    keys = ["name", "model", "plant", "omega", "verdict", "rms_xy", "max_xy", "max_tilt_deg",
            "max_yaw_deg", "steps", "fallback_steps", "solve_p50", "solve_p99", "wall_time",
            "duration", "error"]
    with paths["csv"].open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in results:
            w.writerow(r)
    ratio = {f"{p}@{w:g}": v for (p, w), v in ratios(results).items()}
    paths["json"].write_text(json.dumps({"command": command, "tracked_m": TRACKED_M,
                                         "ratio_target": RATIO_TARGET, "ltv_over_nmpc": ratio,
                                         "cells": results}, indent=1, default=str))
    plot_envelope(results, paths["png"])
    return paths


def main(args: Any, console: Any) -> int:
    """``reproduce --envelope`` (arguments parsed by :mod:`.cli`): run the grid, write the
    outputs, print the table. Exit codes: 0 every cell ran; 1 a cell crashed (or, with
    ``--strict``, an ``ltv`` or ``nmpc`` cell was not tracked); 2 bad arguments."""
    from quad_sim.errors import QuadError

    models = [m.strip() for m in (args.envelope_models or ",".join(MODELS)).split(",")
              if m.strip()]
    # --quick: two rates only, each still flown three periods (the 3 rad/s cells need two to
    # settle from rest).
    omegas = (1.5, OMEGAS[-1]) if args.quick else OMEGAS
    periods = PERIODS
    try:
        grid = cells(models, omegas)
        for c in grid:
            cell_scenario(c, periods)
    except QuadError as exc:
        console.print(f"reproduce: {exc}", markup=False)
        return 2
    out = Path(args.out or Path("bags") / time.strftime("envelope_%Y%m%d_%H%M%S"))
    command = "reproduce --envelope" + (" --quick" if args.quick else "") + (
        f" --envelope-models {','.join(models)}" if args.envelope_models else "")
    console.print(f"reproduce --envelope: {len(grid)} cell(s) in process on "
                  f"{max(1, args.jobs)} process(es) -> {out}", markup=False)

    def progress(rec: dict) -> None:
        err = "" if rec.get("rms_xy") is None else (
            f" rms {rec['rms_xy'] * 1e3:.1f} mm, max {rec['max_xy'] * 1e3:.1f} mm")
        console.print(f"  {rec['name']:<36} {rec['verdict']:<12}{err} "
                      f"({rec.get('wall_time', 0.0):.0f} s)", markup=False)

    try:
        results = run_envelope(grid, args.jobs, periods, progress)
    except QuadError as exc:
        console.print(f"reproduce: {exc}", markup=False)
        return 2
    paths = write_outputs(out, results, command)
    print(table_markdown(results, command))
    print(f"envelope: {paths['md']}  (table {paths['csv']}, figure {paths['png']})")
    if any(r.get("error") and r["verdict"] == "lost" and "rms_xy" not in r for r in results):
        return 1
    if args.strict and any(r["verdict"] != "tracked" for r in results
                           if r["model"] in ("ltv", "nmpc")):
        return 1
    return 0
