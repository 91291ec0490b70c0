"""``campaign``: Monte Carlo robustness and tuning sweeps over scenarios, on every core here
or on a Dask cluster, with a results table and a report.

    campaign run config/campaigns/mismatch_robustness.yaml     # local Dask cluster, all cores
    campaign run FILE --scheduler tcp://127.0.0.1:8786         # an existing Dask cluster
    campaign run FILE --ros                                    # each run through the ROS graph
    campaign run FILE --only g1-s07 --rerun                    # one run again, alone
    campaign list FILE                                         # validate, list the runs

A campaign file is a base scenario plus grids and seeded random distributions over dotted
paths into the scenario (format: :mod:`.spec`). Every run's scenario is built and checked
before any run starts. Finished runs are cached by the hash of their resolved scenario and
the code revision (``<out>/cache/``), so a rerun (after Ctrl-C, or with more samples) runs
only what is missing. Output in ``<out>`` (default ``bags/campaign_<name>/``):
``results.parquet`` (one row per run: :mod:`.results`), ``report.md`` + ``figures/``
(:mod:`.report`) and ``scenarios/<run>.yaml`` for the worst runs.

Exit codes: 0 done (failed runs are results, not errors), 1 interrupted by SIGINT or SIGTERM
(finished runs kept), 2 bad campaign file or arguments, or no scheduler at ``--scheduler``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from quad_sim.errors import QuadError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a campaign (resumes from its cache)")
    run.add_argument("file", help="campaign YAML (format: quad_mpc/tools/campaign/spec.py)")
    run.add_argument("--out", default=None,
                     help="output folder (default bags/campaign_<name>; reruns resume there)")
    run.add_argument("--cache", default=None,
                     help="cache folder of finished runs (default <out>/cache; share it "
                          "between campaigns to reuse identical runs)")
    run.add_argument("--table", default="results.parquet",
                     help="results table file name in <out>: .parquet or .csv")
    run.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                     help="worker processes of the local Dask cluster (default: every core)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="send the runs to this existing Dask scheduler (tcp://host:port)")
    run.add_argument("--dashboard", default=None, metavar="[127.0.0.1:]PORT",
                     help="serve the local cluster's Dask dashboard there (default: off)")
    run.add_argument("--ros", action="store_true",
                     help="fly each run through the ROS graph (four node processes, lockstep; "
                          "one ROS_DOMAIN_ID per worker)")
    run.add_argument("--domain-base", type=int, default=None,
                     help="ROS_DOMAIN_ID of worker 0 with --ros (worker i: base + i; default: "
                          "$ROS_DOMAIN_ID, else 40)")
    run.add_argument("--only", action="append", default=[], metavar="RUN_ID",
                     help="run only this run (repeatable); prints its result, no report")
    run.add_argument("--rerun", action="store_true",
                     help="run again even if cached (the new result replaces the old)")
    lst = sub.add_parser("list", help="validate a campaign and list its runs (runs nothing)")
    lst.add_argument("file")
    lst.add_argument("--ros", action="store_true", help="keys of the --ros runs")
    return parser


class _Line:
    """The live progress line: done/total, failures, runs/s, ETA (rich, on stderr)."""

    def __init__(self, total: int, cached: int, failures: int) -> None:
        from quad_mpc.tools import console as tool_console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
            TimeRemainingColumn

        self.progress = Progress(TextColumn("campaign"), BarColumn(bar_width=24),
                                 MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                                 TextColumn("ETA"), TimeRemainingColumn(),
                                 console=tool_console(), transient=False)
        self.start, self.ran, self.failures = time.monotonic(), 0, failures
        self.task = self.progress.add_task("", total=total, completed=cached,
                                           info=self._info())

    def _info(self) -> str:
        rate = self.ran / max(time.monotonic() - self.start, 1e-9)
        return f"failures {self.failures}, {rate:.2f} runs/s"

    def advance(self, failed: bool) -> None:
        self.ran += 1
        self.failures += int(failed)
        self.progress.update(self.task, advance=1, info=self._info())


def _worst(table, n: int, command: str, out: Path, runs_by_id: dict) -> list[dict[str, Any]]:
    import math

    import yaml

    from quad_mpc.scenario import plain

    rows = table.to_pylist()

    def badness(r: dict) -> tuple:
        vals = [r[f"nrmse_{a}"] for a in "xyz"]
        vals = [v if v is not None and math.isfinite(v) else math.inf for v in vals]
        return (r["failed"], r["verdict"] == "lost", max(vals))

    worst = sorted(rows, key=badness, reverse=True)[:n]
    folder = out / "scenarios"
    for w in worst:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{w['run_id']}.yaml"
        path.write_text(yaml.safe_dump(plain(runs_by_id[w["run_id"]].mapping),
                                       sort_keys=False))
        w["commands"] = [f"{command} --only {w['run_id']} --rerun",
                         f"reproduce --scenario {shlex.quote(str(path))}"
                         + ("" if "--ros" in command else " --in-process")]
    return worst


def _base_command(args: argparse.Namespace) -> str:
    parts = ["campaign", "run", args.file]
    if args.out:
        parts += ["--out", args.out]
    if args.ros:
        parts.append("--ros")
    return " ".join(shlex.quote(p) for p in parts)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from quad_mpc.tools.campaign.sample import expand
    from quad_mpc.tools.campaign.spec import load_campaign

    try:
        campaign, path = load_campaign(args.file)
        runs = expand(campaign, path, ros=args.ros)
    except QuadError as exc:
        print(f"campaign: {exc}", file=sys.stderr)
        return 2
    if args.command == "list":
        for r in runs:
            print(f"{r.run_id}  seed={r.seed}  key={r.key}  {r.params}")
        print(f"{len(runs)} runs", file=sys.stderr)
        return 0
    return _run(args, campaign, runs)


def _run(args: argparse.Namespace, campaign, runs) -> int:
    from quad_mpc.tools.campaign.execute import cluster, default_domain_base, run_all
    from quad_mpc.tools.campaign.results import Cache, build_table, write_table

    if args.table and Path(args.table).suffix not in (".parquet", ".csv"):
        print(f"campaign: --table must end in .parquet or .csv, got {args.table!r}",
              file=sys.stderr)
        return 2
    by_id = {r.run_id: r for r in runs}
    unknown = [i for i in args.only if i not in by_id]
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], list(by_id), n=1)
        print(f"campaign: no run {unknown[0]!r} in {args.file}"
              + (f" (did you mean {close[0]!r}?)" if close else
                 f"; runs are {runs[0].run_id} .. {runs[-1].run_id}"), file=sys.stderr)
        return 2
    selected = [by_id[i] for i in args.only] if args.only else runs
    out = Path(args.out or Path("bags") / f"campaign_{campaign.name}")
    cache = Cache(args.cache or out / "cache")
    results: dict[str, dict] = {}
    if not args.rerun:
        for r in selected:
            hit = cache.get(r.key)
            if hit is not None:
                results[r.key] = hit
    todo = list(dict.fromkeys(r.key for r in selected if r.key not in results))
    mapping = {r.key: r.mapping for r in selected}
    failure = set(campaign.failure)
    print(f"campaign {campaign.name}: {len(selected)} runs, {len(selected) - len(todo)} "
          f"cached, {len(todo)} to run -> {out}", file=sys.stderr)
    start = time.monotonic()
    interrupted = False
    if todo:
        cached_failures = sum(results[k]["verdict"] in failure for k in results)
        line = _Line(len(set(mapping)), len(set(mapping)) - len(todo), cached_failures)

        def on_result(key: str, result: dict) -> None:
            cache.put(key, result)
            results[key] = result
            line.advance(result["verdict"] in failure)

        domain = args.domain_base if args.domain_base is not None else default_domain_base()
        from quad_mpc.signals import signals_raising

        try:
            # SIGINT and SIGTERM interrupt explicitly: a campaign started from a script in the
            # background inherits SIGINT ignored, and Python then raises no KeyboardInterrupt
            # (a `kill -INT` did nothing and the campaign ran to its end); SIGTERM's default
            # would end the process without closing the cluster.
            with signals_raising(), line.progress, \
                    cluster(args.scheduler, args.jobs, args.dashboard) as client:
                run_all(client, [(k, mapping[k]) for k in todo], on_result, ros=args.ros,
                        bag_root=str((out / "bags").resolve()) if args.ros else None,
                        domain_base=domain)
        except KeyboardInterrupt:
            interrupted = True
            print(f"campaign: interrupted; {len(results)} finished run(s) kept in {cache.folder}"
                  "; rerun the same command to continue", file=sys.stderr)
        except OSError as exc:  # e.g. no scheduler at --scheduler
            print(f"campaign: cannot reach the Dask scheduler: {exc}", file=sys.stderr)
            return 2
    wall = time.monotonic() - start
    if args.only:
        for r in selected:
            res = results.get(r.key)
            if res is not None:
                print(f"{r.run_id}: {res['verdict']}  nRMSE x/y/z = "
                      + " / ".join(_pct(res[f"nrmse_{a}"]) for a in "xyz")
                      + f" %  {r.params}" + (f"  error: {res['error']}" if res["error"] else ""))
        return 1 if interrupted else 0
    from quad_mpc.bag.provenance import collect
    from quad_mpc.tools.campaign.report import write_report
    from quad_mpc.tools.campaign.sample import code_revision

    table = build_table(runs, results, failure)
    table_path = write_table(table, out / args.table)
    prov = {**collect(campaign.model_dump(mode="json")), "code_revision": code_revision()}
    command = _base_command(args)
    worst = _worst(table, campaign.worst, command, out, by_id)
    report = write_report(out, table, campaign, command, worst, prov, len(runs), wall)
    n_failed = sum(table.column("failed").to_pylist())
    print(f"campaign {campaign.name}: {table.num_rows}/{len(runs)} runs, {n_failed} failed; "
          f"table {table_path}, report {report}")
    return 1 if interrupted else 0


def _pct(v: Any) -> str:
    return "-" if v is None else f"{v:.2f}"
