"""``reproduce``: the paper's experiments side by side with its Table 2 and Figures 2-5.

Usage::

    reproduce                    # Table 2 (3 trajectories x {no disturbance, disturbance}
                                 # x {paper configuration, our fast configuration}) through
                                 # the ROS graph + the Figure 2 (N) and Figure 3 (disturbance)
                                 # sweeps in process
    reproduce --full             # the sweeps through the ROS graph too
    reproduce --scenario my.yaml # your own scenario file(s), same pipeline; a fleet file
                                 # (quad_mpc.fleet) flies every vehicle in one graph
    reproduce --in-process       # everything ROS-free (same core objects, all cores)

Every ROS run starts sim_node, mpc_node, reference_node and recorder_node as separate
processes in lockstep and leaves a bag under ``bags/<run>/<scenario>/``; the report goes to
``bags/<run>/report.md`` + ``report.json`` + ``figures/``. Every run gets a verdict (ok,
degraded, lost: quad_mpc.analysis.verdict). Exit codes: 0 every run completed and was analysed,
1 one did not (or, with --strict, one was lost), 2 bad arguments or scenario.

Modules: :mod:`.cases` (what runs, the paper's numbers), :mod:`.runner` (one case -> one
record), :mod:`.figures` (Figures 2-5), :mod:`.report` (report.md/json, computed sentences),
:mod:`.cli` (progress, final table, exit code), :mod:`.sample` (re-records bags/sample).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import queue
import random
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from quad_mpc.tools import console as tool_console
from quad_sim.errors import QuadError

__all__ = ["main"]

#: The groups of the Figure 2 and 3 sweeps (drawn from their records together).
SWEEP_GROUPS = ("fig2", "fig3")


def _summary(results: list[dict]) -> Table:
    from quad_mpc.tools.reproduce.runner import HEADLINE

    table = Table(title="normalized RMSE = RMSE / RMS(reference) x 100 [%] (headline)")
    for col in ("run", "path", "verdict", "nRMSE x", "y", "z", "RTF"):
        table.add_column(col, justify="left" if col in ("run", "path", "verdict") else "right")
    for r in results:
        level = r["verdict"]["level"]
        style = {"ok": "green", "degraded": "yellow"}.get(level, "bold red")
        vals = (["-"] * 3 if "tracking" not in r else
                [f"{r['tracking'][a][HEADLINE]:.2f}" if r["tracking"][a][HEADLINE] is not None
                 else "n/a" for a in "xyz"])
        rtf = r.get("real_time_factor")
        table.add_row(r["name"], r["path"], f"[{style}]{level}[/]", *vals,
                      f"{rtf:.1f}x" if rtf else "-")
    return table


def main(argv: list[str] | None = None) -> int:
    from quad_mpc.signals import signals_raising
    from quad_mpc.tools.reproduce.background import Background, Done
    from quad_mpc.tools.reproduce.cases import build_cases
    from quad_mpc.tools.reproduce.runner import fly_case, run_records

    parser = argparse.ArgumentParser(prog="reproduce", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true",
                        help="run the Figure 2 and 3 sweeps through the ROS graph too")
    parser.add_argument("--no-sweeps", action="store_true",
                        help="Table 2 only (no Figure 2 / 3 sweeps)")
    parser.add_argument("--scenario", action="append", default=[], metavar="FILE",
                        help="run this scenario file instead of the paper's (repeatable)")
    parser.add_argument("--in-process", action="store_true",
                        help="every run in process, on all cores (no ROS, no bags)")
    parser.add_argument("--quick", action="store_true",
                        help="10 s runs (a smoke test; the report says so)")
    parser.add_argument("--no-check", action="store_true",
                        help="skip the in-process cross-check of each ROS run")
    parser.add_argument("--strict", action="store_true",
                        help="exit 1 also when a run is classified lost")
    parser.add_argument("--verbose", action="store_true",
                        help="per-run warnings, reasons and log locations")
    parser.add_argument("--out", default=None, help="output directory (default bags/<run>)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="processes for in-process runs")
    parser.add_argument("--ros-jobs", type=int, default=1,
                        help="ROS runs flown side by side, each on a ROS_DOMAIN_ID of its own "
                             "(default 1: the flights' node processes and the two workers "
                             "that analyse them keep 2 cores busy)")
    parser.add_argument("--ros-domain", default="private", metavar="caller|private|ID",
                        help="ROS_DOMAIN_ID the runs fly on: private (default) a random one "
                             "that is not the caller's, printed at the start; caller this "
                             "shell's $ROS_DOMAIN_ID (nodes started by hand, e.g. viewer_node, "
                             "see the run; one run at a time); ID that domain (with "
                             "--ros-jobs N: ID .. ID+N-1)")
    parser.add_argument("--envelope", action="store_true",
                        help="the flight envelope instead: circles up to 3 rad/s for each "
                             "controller model, in process (docs/controller.md, section 8)")
    parser.add_argument("--envelope-models", default=None, metavar="LIST",
                        help="with --envelope: comma-separated models (default hover,ltv,nmpc)")
    args = parser.parse_args(argv)
    console = tool_console()
    if args.envelope:
        from quad_mpc.tools.reproduce import envelope

        return envelope.main(args, console)
    try:
        cases = build_cases(args.full, args.quick, args.scenario,
                            sweeps=not args.no_sweeps)
    except QuadError as exc:
        console.print(f"reproduce: {exc}", markup=False)
        return 2
    try:
        flight_domains = ros_domains(args.ros_domain, args.ros_jobs,
                                     os.environ.get("ROS_DOMAIN_ID", ""))
    except ValueError as exc:
        console.print(f"reproduce: {exc}", markup=False)
        return 2
    if args.in_process:
        for c in cases:
            c.ros = False
    out = Path(args.out or Path("bags") / time.strftime("reproduce_%Y%m%d_%H%M%S"))
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    results: list[dict] = []
    ros_cases = [c for c in cases if c.ros]
    local_cases = [c for c in cases if not c.ros]
    console.print(f"reproduce: {len(ros_cases)} run(s) through ROS, {len(local_cases)} in "
                  f"process -> {out}", markup=False)
    if ros_cases:
        console.print(f"reproduce: flying on ROS_DOMAIN_ID {_listed(flight_domains)} "
                      f"(--ros-domain {args.ros_domain})", markup=False)
    columns = (TextColumn("{task.description}"), BarColumn(bar_width=20),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TextColumn("ETA"),
               TimeRemainingColumn())
    interrupted = 0
    figures = None
    # The analyses (bag -> figures, verdict), the in-process twins of the ROS runs and the
    # in-process runs go to background processes that only take the CPU the lockstep graph
    # leaves idle, so the graph flies one run after another without waiting for them.
    # The longest flights first (most control steps): the two domains end together and the
    # last analyses are of short runs. The records stay in case order.
    order = sorted(ros_cases, key=lambda c: -c.scenario.n_steps)
    post = Background(args.jobs, [c for c in order if not _is_fleet(c)]
                      if not args.no_check else [], local_cases, out)
    try:
        with Progress(*columns, console=console, transient=False) as progress, \
                signals_raising(), contextlib.ExitStack() as servers:
            domains: queue.Queue = queue.Queue()
            for d in flight_domains:
                domains.put(d)
            cancel = threading.Event()
            # One set of served node processes per domain: the runs after its first start
            # without process start-up and discovery (quad_mpc.ros.process.NodePool).
            from quad_mpc.ros.process import NodePool
            pools: dict = {}
            servers.callback(lambda: NodePool.close_all(list(pools.values())))
            # The servers of the first flights start now: they import and join the graph
            # while the flights are being prepared.
            from quad_mpc.ros.launch import NODES
            served = sum(not _is_fleet(c) for c in ros_cases)
            for domain in list(domains.queue)[:served]:
                pools[domain] = NodePool(out / "_node_servers" / str(domain), domain)
                pools[domain].start(NODES)
            rtf: list[float] = []          # real-time factors of the flights so far

            def shown(case, recs):
                progress.update(tasks[case.scenario.name], completed=sim_of(case),
                                info=_line(recs[0]) if len(recs) == 1
                                else f"{len(recs)} vehicles: " + ", ".join(
                                    r["verdict"]["level"] for r in recs))
                for rec in recs:
                    _verbose(console, rec, args.verbose)

            tasks: dict = {}

            def sim_of(case) -> float:
                return case.scenario.n_steps * case.scenario.control_period

            def fly(case):
                s = case.scenario
                sim = sim_of(case)
                guess = sum(rtf) / len(rtf) if rtf else None
                task = tasks[s.name] = progress.add_task(
                    f"{s.name:<26}", total=sim, info=f"{sim:.0f} s simulated, running")

                def tick(elapsed, task=task, guess=guess, sim=sim):
                    # The node processes do not report their simulated time; the bar moves at
                    # the mean real-time factor of the runs already finished (none: no bar).
                    if guess:
                        progress.update(task, completed=min(elapsed * guess, 0.99 * sim))

                domain = domains.get()   # a free domain: no two flights share one
                if domain not in pools:
                    pools[domain] = NodePool(out / "_node_servers" / str(domain), domain)
                try:
                    if _is_fleet(case):
                        recs = run_records(case, out, check=not args.no_check, progress=tick,
                                    domain_id=domain, cancel=cancel)
                        shown(case, recs)
                        done = post.analyses[s.name] = Done(recs)
                        return done
                    rec = fly_case(case, out, progress=tick, cancel=cancel, pool=pools[domain])
                finally:
                    domains.put(domain)
                if rec.get("wall_time"):
                    rtf.append(sim / rec["wall_time"])
                progress.update(task, completed=0.99 * sim, info="flown, analysing")
                return post.analyse(case, rec, not args.no_check,
                                    lambda recs, case=case: shown(case, recs))

            analysed: dict[int, Any] = {}
            if args.ros_jobs <= 1:
                # In this thread: the run takes SIGINT/SIGTERM itself (see run_ros).
                for case in order:
                    analysed[id(case)] = fly(case)
            else:
                flights = ThreadPoolExecutor(max_workers=args.ros_jobs)
                try:
                    for case, done in zip(order, flights.map(fly, order)):
                        analysed[id(case)] = done
                except KeyboardInterrupt:
                    # Signals reach this thread only: the flights stop through ``cancel``,
                    # each stopping its nodes as run_ros does on a SIGINT.
                    cancel.set()
                    raise
                finally:
                    flights.shutdown(wait=True, cancel_futures=True)
            # Every flight is over: the node servers end while the last analyses run.
            servers.close()
            # The sweep figures need the sweep records only (in ``make demo`` the in-process
            # runs, done during the flights): a worker draws them beside the last analyses.
            sweeps = post.sweep_figures(
                [analysed[id(c)] for c in ros_cases if c.group in SWEEP_GROUPS]
                + [f for c, f in post.local if c.group in SWEEP_GROUPS], out / "figures")
            for case in ros_cases:
                results.extend(analysed[id(case)].result())
            if local_cases:
                task = progress.add_task(f"{'in process':<26}", total=len(local_cases),
                                         info=f"{len(local_cases)} runs")
                for recs in post.local_results():
                    results.extend(recs)
                    for rec in recs:
                        progress.update(task, info=f"{rec['name']}: {_line(rec)}")
                        _verbose(console, rec, args.verbose)
                    progress.update(task, advance=1)
            figures = sweeps.result()
        post.close()
    except KeyboardInterrupt as exc:
        # run_ros stopped every node and closed (or reindexed) the bag before this arrives;
        # the report has the runs analysed so far
        post.terminate()
        results[:] = post.finished(cases)
        signum = getattr(exc, "signum", signal.SIGINT)
        interrupted = 128 + signum
        console.print(f"reproduce: interrupted ({signal.Signals(signum).name}); writing the "
                      "report of the finished runs", markup=False)
    try:
        with signals_raising():
            report = _write_outputs(out, cases, results, start, args.quick, figures)
    except KeyboardInterrupt as exc:
        console.print("reproduce: interrupted while writing the report", markup=False)
        return 128 + getattr(exc, "signum", signal.SIGINT)
    incomplete = [r["name"] for r in results if r.get("error")]
    lost = [r["name"] for r in results if r["verdict"]["level"] == "lost"]
    print(f"report: {report}  (figures: {out / 'figures'}/, bags and analyses: {out}/)")
    if interrupted:
        return interrupted
    expected = sum(len(c.scenario) if _is_fleet(c) else 1 for c in cases)
    if len(results) < expected or incomplete:
        print(f"reproduce: {expected - len(results) + len(incomplete)} of {expected} runs "
              f"did not complete or were not analysed: {', '.join(incomplete)}", file=sys.stderr)
        return 1
    if lost:
        print(f"reproduce: {len(lost)} run(s) lost: {', '.join(lost)}"
              + (" (--strict: failing)" if args.strict else ""), file=sys.stderr)
        if args.strict:
            return 1
    return 0


def _is_fleet(case) -> bool:
    from quad_mpc.fleet import Fleet

    return isinstance(case.scenario, Fleet)


#: The ROS domain ids a run may use (0-232: the ports of higher ones overflow on Linux).
DOMAIN_RANGE = range(0, 233)


def ros_domains(choice: str, jobs: int, caller: str = "") -> list[int]:
    """The ROS_DOMAIN_IDs of the concurrent flights: one per ROS run flown side by side.

    Parameters
    ----------
    choice : str
        ``"private"``: ``jobs`` distinct random domains, never the caller's, so a run meets
        neither nodes started by hand nor its neighbour (anything else that happens to use the
        domain is not paired with the run's token: its messages are rejected and counted);
        ``"caller"``: the caller's domain (``caller``; 0 when unset), one flight at a time, so
        nodes the caller started (a viewer) see the run; a number: that domain and the next
        ``jobs - 1``.
    jobs : int
        Flights side by side (``--ros-jobs``; at least one).
    caller : str
        The caller's ``ROS_DOMAIN_ID`` ("" when unset).

    Returns
    -------
    list of int
        ``max(1, jobs)`` distinct domain ids in 0-232.

    Raises
    ------
    ValueError
        ``choice`` is none of the above, a domain out of range, or ``caller`` with ``jobs > 1``.

    Examples
    --------
    >>> ros_domains("caller", 1, "17")
    [17]
    >>> ros_domains("40", 2)
    [40, 41]
    """
    jobs = max(1, jobs)
    try:
        own = int(caller or 0)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={caller!r} is not a number (allowed: "
                         f"{DOMAIN_RANGE.start}-{DOMAIN_RANGE.stop - 1})") from None
    if choice == "private":
        free = [d for d in DOMAIN_RANGE if d not in (own, 0)]
        base = random.SystemRandom().randrange(len(free) - jobs)
        return free[base:base + jobs]
    if choice == "caller":
        if jobs > 1:
            raise ValueError(f"--ros-domain caller flies one run at a time on the caller's "
                             f"domain; --ros-jobs {jobs} needs private or a first domain id")
        first = own
    else:
        try:
            first = int(choice)
        except ValueError:
            raise ValueError(f"--ros-domain {choice!r}: expected caller, private or a "
                             "domain id") from None
    if first not in DOMAIN_RANGE or first + jobs - 1 not in DOMAIN_RANGE:
        raise ValueError(f"ROS domain {first}" + (f"..{first + jobs - 1}" if jobs > 1 else "")
                         + f" out of range (allowed: {DOMAIN_RANGE.start}-"
                         f"{DOMAIN_RANGE.stop - 1})")
    return list(range(first, first + jobs))


def _listed(domains: list[int]) -> str:
    return ", ".join(map(str, domains))


def _write_outputs(out: Path, cases: list, results: list[dict], start: float,
                   quick: bool, figs: dict | None = None) -> Path:
    """Sweep figures (unless drawn already: ``figs``), report and summary table of
    ``results``; returns the report's path."""
    from quad_mpc.bag.provenance import collect
    from quad_mpc.tools.reproduce.report import write_report

    if figs is None:
        from quad_mpc.tools.reproduce.figures import sweep_figures
        from quad_mpc.tools.reproduce.runner import HEADLINE

        figs = sweep_figures(results, out / "figures", HEADLINE)
    prov = collect([c.scenario.to_mapping() for c in cases])   # a fleet: every vehicle
    report = write_report(out, results, time.monotonic() - start, prov, quick, figs)
    tool_console(stderr=False).print(_summary(results))
    return report


def _line(rec: dict) -> str:
    level = rec["verdict"]["level"]
    rtf = rec.get("real_time_factor")
    return (f"{level}" + (f", {rec['sim_time']:.0f} s simulated" if "sim_time" in rec else "")
            + (f", {rtf:.1f}x real time" if rtf else "")
            + (f" - {rec['error']}" if rec.get("error") else ""))


def _verbose(console: Any, rec: dict, verbose: bool) -> None:
    if not verbose:
        return
    for reason in rec["verdict"]["reasons"]:
        console.print(f"  {rec['name']}: {reason}", markup=False)
    for w in rec.get("warnings", []):
        console.print(f"  {rec['name']}: warning: {w}", markup=False)
    if rec.get("logs"):
        console.print(f"  {rec['name']}: node logs in {rec['logs']}", markup=False)
