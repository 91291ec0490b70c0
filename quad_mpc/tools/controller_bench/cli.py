"""``controller-bench``: fly every selected controller over the standard suite
(:mod:`~quad_mpc.tools.controller_bench.suite`) in process or, with ``--ros``, through the
ROS graph, on the campaign's Dask cluster, and write one table and its figures.

    controller-bench                           # every installed controller, full suite
    controller-bench --controllers mpc,pid --quick --out /tmp/bench
    controller-bench --controllers pid --quick --ros   # the same cells through the graph

Outputs in ``--out``: ``controller_bench.csv`` and ``controller_bench.md`` (one row per
controller and cell: worst-axis normalized RMSE [% of the reference's RMS, the project's
headline], 3-D RMSE and largest error [m], verdict, controller step time p50/p99 [ms]), a
per-controller summary in the Markdown, and ``controller_bench_nrmse.png``. Exit code 0 when
every run completed, 1 if any was lost, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path
from typing import Any

from quad_mpc.tools.campaign.execute import DOMAIN_BASE, default_domain_base
from quad_sim.errors import QuadError

COLUMNS = ("controller", "trajectory", "condition", "nrmse_pct", "rmse_m", "max_error_m",
           "verdict", "step_p50_ms", "step_p99_ms", "error")


def bench_one(mapping: dict[str, Any], ros: bool = False, bag_root: str | None = None,
              domain_base: int = DOMAIN_BASE) -> dict[str, Any]:
    """Fly one cell (in a worker) and return its row; never raises.

    ``ros``: through the four node processes (on this worker's own ROS domain,
    ``domain_base`` + the worker's index, as ``campaign --ros``), the bag under ``bag_root``;
    else in process. The metrics come from the same evaluation either way.
    """
    from quad_mpc import closed_loop
    from quad_mpc.analysis import evaluate
    from quad_mpc.analysis.verdict import classify
    from quad_mpc.scenario import Scenario
    from quad_mpc.tools.reproduce.runner import HEADLINE

    row: dict[str, Any] = {k: math.nan for k in COLUMNS}
    row["error"] = ""
    run = result = None
    try:
        scenario = Scenario.from_mapping(mapping)
        if ros:
            run, row["error"] = _fly_ros(scenario, Path(bag_root or "."), domain_base)
        else:
            run = closed_loop.run(scenario)
            row["error"] = run.error
        result = evaluate(run)
        data = result.to_json()
        track = data["tracking"]
        row["nrmse_pct"] = max(track[a][HEADLINE] for a in "xyz"
                               if track[a][HEADLINE] is not None)
        row["rmse_m"] = track["xyz"]["rmse"]
        step = data["solver"].get("step_time") or {}
        row["step_p50_ms"] = 1e3 * step.get("p50", math.nan)
        row["step_p99_ms"] = 1e3 * step.get("p99", math.nan)
    except (QuadError, ValueError, ArithmeticError) as exc:
        row["error"] = row["error"] or f"{type(exc).__name__}: {exc}"
    err = None if result is None else result.position - result.reference
    verdict = classify(run, row["error"], err).to_json()
    row["verdict"] = verdict["level"]
    row["max_error_m"] = verdict["max_error_m"]
    return row


def _fly_ros(scenario: Any, bag_root: Path, domain_base: int) -> tuple[Any, str]:
    """One cell through the ROS graph: its run data from the bag, and the flight's error."""
    from quad_mpc.analysis import extract
    from quad_mpc.tools.campaign.execute import _domain_id
    from quad_mpc.tools.reproduce.cases import Case
    from quad_mpc.tools.reproduce.runner import fly_case

    try:
        from distributed import get_worker

        get_worker()
        domain = _domain_id(domain_base)     # a worker: base + its index
    except (ImportError, ValueError):
        domain = domain_base                 # --jobs 0: this process flies alone
    rec = fly_case(Case(scenario, "bench", ros=True), bag_root, domain_id=domain)
    if "bag" not in rec:
        raise QuadError(rec["error"] or "the ROS flight left no bag")
    return extract(Path(rec["bag"])), rec["error"]


def _parser() -> argparse.ArgumentParser:
    from quad_mpc.tools.controller_bench.suite import CONDITIONS, TRAJECTORIES

    p = argparse.ArgumentParser(prog="controller-bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", default="", help="comma-separated controller names "
                   "(default: every installed controller)")
    p.add_argument("--trajectories", default="", help="comma-separated subset of the suite's "
                   f"trajectories ({', '.join(TRAJECTORIES)})")
    p.add_argument("--conditions", default="", help="comma-separated subset of the suite's "
                   f"conditions ({', '.join(CONDITIONS)})")
    p.add_argument("--duration", type=float, default=20.0, help="simulated time per run [s] "
                   "(default 20)")
    p.add_argument("--quick", action="store_true", help="two cells only (circle nominal, step "
                   "with wind and mismatch)")
    p.add_argument("--ros", action="store_true", help="fly every cell through the ROS graph "
                   "(the four node processes, each worker on its own ROS domain; bags in "
                   "OUT/bags) instead of in process")
    p.add_argument("--domain-base", type=int, default=None, help="ROS_DOMAIN_ID of worker 0 "
                   "with --ros (worker i: base + i; default: this shell's ROS_DOMAIN_ID, else "
                   f"{DOMAIN_BASE})")
    p.add_argument("--jobs", type=int, default=None, help="local worker processes (default: "
                   "every core); 0: fly in this process, no cluster")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--out", type=Path, default=Path("controller_bench"),
                   help="output folder (default ./controller_bench)")
    return p


def _select(args: argparse.Namespace) -> tuple[list[str], list[str] | None, list[str] | None]:
    from quad_mpc.controllers import installed, load
    from quad_mpc.tools.controller_bench.suite import CONDITIONS, TRAJECTORIES

    names = [n for n in args.controllers.split(",") if n] or list(installed())
    for name in names:
        load(name)                      # unknown: one line naming the installed ones
    trajs = [t for t in args.trajectories.split(",") if t] or None
    for t in trajs or ():
        if t not in TRAJECTORIES:
            raise QuadError(f"unknown trajectory {t!r}; the suite has {', '.join(TRAJECTORIES)}")
    conds = [c for c in args.conditions.split(",") if c] or None
    for c in conds or ():
        if c not in CONDITIONS:
            raise QuadError(f"unknown condition {c!r}; the suite has {', '.join(CONDITIONS)}")
    if not (args.duration > 0 and math.isfinite(args.duration)):
        raise QuadError(f"--duration must be a positive number of seconds, got {args.duration}")
    return names, trajs, conds


def _fly(cells: list, args: argparse.Namespace) -> list[dict[str, Any]]:
    rows: dict[str, dict] = {}

    def keep(cell, row: dict) -> None:
        rows[cell.name] = {**row, "controller": cell.controller, "trajectory": cell.trajectory,
                           "condition": cell.condition}
        print(f"  {len(rows)}/{len(cells)} {cell.name}: {row['verdict']}, nRMSE "
              f"{row['nrmse_pct']:.2f} %", flush=True)

    base = default_domain_base() if args.domain_base is None else args.domain_base
    bench = (args.ros, str((args.out / "bags").resolve()) if args.ros else None, base)
    if args.jobs == 0 and not args.scheduler:
        for cell in cells:
            keep(cell, bench_one(cell.mapping, *bench))
    else:
        from distributed import as_completed

        from quad_mpc.tools.campaign.execute import cluster

        with cluster(args.scheduler, args.jobs) as client:
            futures = {client.submit(bench_one, c.mapping, *bench, key=f"bench-{c.name}",
                                     pure=False): c for c in cells}
            try:
                for fut in as_completed(futures):
                    keep(futures[fut], fut.result())
            except BaseException:
                client.cancel(list(futures))
                raise
    return [rows[c.name] for c in cells]


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.3g}"
    return str(v)


def write_outputs(rows: list[dict[str, Any]], out: Path, command: str) -> list[Path]:
    """The CSV, the Markdown table (with a per-controller summary) and the figure."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "controller_bench.csv", out / "controller_bench.md"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows({k: r[k] for k in COLUMNS} for r in rows)
    lines = [f"# Controller benchmark", "", f"Command: `{command}`", "",
             "| " + " | ".join(COLUMNS[:-1]) + " |", "|" + "---|" * (len(COLUMNS) - 1)]
    lines += ["| " + " | ".join(_fmt(r[k]) for k in COLUMNS[:-1]) + " |" for r in rows]
    lines += ["", "## Per controller", "", "| controller | runs | ok | median nRMSE % | "
              "worst max error m | step p99 ms (worst) |", "|---|---|---|---|---|---|"]
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == name]
        nr = sorted(r["nrmse_pct"] for r in mine if not math.isnan(r["nrmse_pct"]))
        med = nr[len(nr) // 2] if nr else math.nan
        lines.append(f"| {name} | {len(mine)} | {sum(r['verdict'] == 'ok' for r in mine)} | "
                     f"{_fmt(med)} | {_fmt(max(r['max_error_m'] for r in mine))} | "
                     f"{_fmt(max(r['step_p99_ms'] for r in mine))} |")
    errors = [f"- {r['controller']} {r['trajectory']} {r['condition']}: {r['error']}"
              for r in rows if r["error"]]
    if errors:
        lines += ["", "## Errors", "", *errors]
    md_path.write_text("\n".join(lines) + "\n")
    return [csv_path, md_path, _figure(rows, out / "controller_bench_nrmse.png")]


def _figure(rows: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    cells = list(dict.fromkeys(f"{r['trajectory']}\n{r['condition']}" for r in rows))
    value = {(r["controller"], f"{r['trajectory']}\n{r['condition']}"): r["nrmse_pct"]
             for r in rows}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(cells) * len(controllers) / 2), 4.0))
    width = 0.8 / len(controllers)
    for i, name in enumerate(controllers):
        ys = [value.get((name, c), np.nan) for c in cells]
        ax.bar(np.arange(len(cells)) + i * width, ys, width, label=name)
    ax.set_xticks(np.arange(len(cells)) + 0.4 - width / 2, cells, fontsize=7, rotation=45,
                  ha="right")
    ax.set_yscale("log")
    ax.set_ylabel("worst-axis nRMSE [% of reference RMS]")
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from quad_mpc.tools.controller_bench.suite import cells

    args = _parser().parse_args(argv)
    try:
        names, trajs, conds = _select(args)
    except QuadError as exc:
        print(f"controller-bench: {exc}", file=sys.stderr)
        return 2
    todo = cells(names, args.duration, args.quick, trajs, conds)
    command = "controller-bench " + " ".join(argv if argv is not None else sys.argv[1:])
    print(f"controller-bench: {len(todo)} runs ({', '.join(names)})", flush=True)
    start = time.perf_counter()
    try:
        rows = _fly(todo, args)
    except KeyboardInterrupt:
        print("controller-bench: interrupted", file=sys.stderr)
        return 130
    for path in write_outputs(rows, args.out, command.strip()):
        print(f"wrote {path}")
    print(f"controller-bench: {time.perf_counter() - start:.1f} s wall")
    return 1 if any(r["verdict"] == "lost" for r in rows) else 0


__all__ = ["COLUMNS", "bench_one", "main", "write_outputs"]
