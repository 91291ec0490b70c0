"""Reliability campaigns at full count, printed as figures (not asserted).

    scripts/run.sh python bench/reliability.py [--full] [--only NAME[,NAME...]] [--json FILE]

Campaigns (NAME): ``properties`` (hypothesis over the core, test/core/test_properties.py),
``malformed`` (malformed /quad/measurement and /quad/reference to a running lockstep mpc_node),
``dropouts`` (measurement and reference dropouts against a realtime mpc_node), ``recording``
(clean SIGINT stops and recorder SIGKILLs of sim_node + mpc_node + recorder_node),
``sigint`` (SIGINT to an mpc_node busy answering measurements), ``corrupt`` (corrupted
copies of bags/sample through the analyze CLI), ``kills`` (recorder SIGKILLs at random moments
beside two CPU hogs: loss, time to disk, readability by rosbags and python mcap after reindex),
``interrupts`` (Ctrl-C / SIGTERM to ``reproduce`` and ``replay --regression`` at random
moments: orphans, unclosed bags, exit codes, stop time) and ``stamps`` (wrong stamps, foreign
senders and a replayed earlier run injected into a lockstep sim_node + mpc_node run; a
measurement flood and a control flood). The campaigns are the package
bench/faults/ (one module each); test/multiprocess/test_faults.py runs their CI share and asserts
the contract, this script runs the full counts with ``--full`` (default: the CI share, a quick
look).

Full counts: 10,000 hypothesis examples; 1,000 malformed messages per topic; 100 measurement
dropouts and 100 reference dropouts; 100 clean stops (half orchestrated, half simultaneous)
and 20 SIGKILLs; 50 SIGINTs to a busy mpc_node; 1,000 corrupted bags; 100 recorder SIGKILLs
under load; 50 signals to reproduce (every 5th a SIGTERM) and 20 to replay --regression;
10,000 wrong stamps and wrong senders, a 5,000-measurement and a 5,000-control flood. About
60 min on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import random
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ("properties", "malformed", "dropouts", "recording", "sigint", "corrupt", "kills",
             "interrupts", "stamps")
FULL = {"properties": 10_000, "malformed": 1000, "dropouts": 100, "clean_stops": 100,
        "kills": 20, "sigint": 50, "corrupt_bags": 1000, "loaded_kills": 100,
        "interrupts": 50, "replay_interrupts": 20, "early_interrupts": 25, "stamps": 10_000,
        "flood": 5000}
#: CPU-bound processes beside the ``kills`` campaign (the machine has 2 cores).
HOGS = 2


def _setup_paths() -> None:
    # The campaigns are the package ``bench.faults``: the repository root goes on the path.
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))


def _stats(values) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if not v.size:
        return "n/a"
    return (f"median {np.median(v):.4f} s, p95 {np.percentile(v, 95):.4f} s, "
            f"max {v.max():.4f} s")


class _Outcomes:
    """pytest plugin: outcome of each test of the property module."""

    def __init__(self) -> None:
        self.outcomes: dict[str, str] = {}
        self.failures: dict[str, str] = {}

    def pytest_runtest_logreport(self, report) -> None:
        if report.when == "call" or report.outcome != "passed":
            name = report.nodeid.split("::")[-1]
            self.outcomes[name] = report.outcome
            if report.outcome == "failed":
                text = str(report.longrepr).strip().splitlines()
                errors = [line.strip() for line in text if "Error" in line or "assert" in line]
                self.failures[name] = (errors[-1] if errors else text[-1])[:160]


def properties(total: int) -> dict:
    os.environ["QUAD_PROPERTY_EXAMPLES"] = str(total)
    os.environ.setdefault("HYPOTHESIS_PROFILE", "ci")
    import pytest

    plugin = _Outcomes()
    started = time.monotonic()
    log = io.StringIO()     # pytest's own report; the figures below summarize it
    with contextlib.redirect_stdout(log):
        pytest.main([str(ROOT / "test" / "core" / "test_properties.py"), "-q",
                     "-p", "no:cacheprovider", "-W", "ignore::RuntimeWarning", "--tb=short"],
                    plugins=[plugin])
    module = sys.modules.get("test_properties")
    counts = dict(module.COUNTS) if module is not None else {}
    failed = sorted(k for k, v in plugin.outcomes.items() if v == "failed")
    fig = {"examples": counts.get("examples", 0), "refused": counts.get("rejected", 0),
           "accepted": counts.get("accepted", 0), "commands": counts.get("commands", 0),
           "tests": len(plugin.outcomes), "failed tests": failed, "pytest log": log.getvalue(),
           "failures": plugin.failures, "seconds": time.monotonic() - started,
           "per property": {k.split(":", 1)[1]: v for k, v in counts.items()
                            if k.startswith("examples:")}}
    print(f"\nproperty-based: {fig['examples']} examples run (incl. the shrinking of "
          f"failures) over {len(fig['per property'])} properties ({fig['seconds']:.0f} s): "
          f"{fig['refused']} refused with a QuadError, {fig['accepted']} accepted; "
          f"{fig['commands']} commands checked finite and inside the input bounds")
    print(f"  tests: {fig['tests']}, failing (bugs found, see the failing test): {len(failed)}")
    for name in failed:
        print(f"    {name}: {fig['failures'].get(name, '')}")
    return fig


def malformed(n: int) -> dict:
    from bench.faults.malformed import malformed_campaign

    fig = malformed_campaign(n)
    fig.pop("log_tail", None)
    alive = "node alive" if fig["alive"] else "NODE DIED"
    bad_m, bad_r = fig["bad measurements"], fig["bad references"]
    print(f"\nmalformed measurements: {bad_m} sent, {alive}, {bad_m} answered with the safe "
          f"command (MODE_INVALID_INPUT): {bad_m - fig['wrong mode']} correct; malformed "
          f"references: {bad_r} sent; interleaved valid: {fig['valid measurements']} "
          f"measurements, {fig['valid references']} references")
    print(f"  {fig['commands']} commands, {fig['non_finite']} non-finite, "
          f"{fig['out_of_bounds']} out of bounds, {fig['unanswered']} unanswered; "
          f"rejected_inputs_total {fig['rejected_total']} (expected "
          f"{fig['expected_rejections']}); exit code {fig['exit_code']}, traceback: "
          f"{fig['traceback']}")
    return fig


def dropouts(n: int) -> dict:
    from quad_mpc.testing.faults import TS
    from bench.faults.dropouts import dropout_campaign

    fig = dropout_campaign(n)
    fig.pop("log_tail", None)
    spec_state, spec_ref = 0.2 + TS, TS
    over_state = sum(v > spec_state for v in fig["state latency"])
    over_ref = sum(v > spec_ref for v in fig["reference latency"])
    print(f"\nmeasurement dropouts (0.5 s, state_timeout 0.2 s): {fig['state detected']}/"
          f"{fig['state cycles']} detected (MODE_STALE_STATE, hover thrust; "
          f"{fig['wrong command or mode']} wrong commands or modes), {fig['state early']} early")
    print(f"  latency last measurement -> MODE_STALE_STATE (node clock): "
          f"{_stats(fig['state latency'])}; {over_state} over state_timeout + Ts = "
          f"{spec_state:.3f} s")
    print(f"  same, received by the test node: {_stats(fig['state latency received'])}; "
          f"normal control ticks on the last measurement: max "
          f"{max(fig['normal ticks on the last measurement'], default=0)} (bound "
          f"state_timeout / Ts + 2 = {round(0.2 / TS) + 2})")
    print(f"  resumed normal mode {fig['state resumed']}/{fig['state cycles']}, fresh data -> "
          f"normal status: {_stats(fig['state resume latency'])}")
    print(f"reference dropouts (samples end, reference_timeout 0.5 s): "
          f"{fig['reference detected']}/{fig['reference cycles']} detected "
          f"(MODE_STALE_REFERENCE), {fig['reference early']} early, "
          f"{fig['normal after stale reference']} normal statuses after it")
    print(f"  latency end + reference_timeout -> MODE_STALE_REFERENCE received: "
          f"{_stats(fig['reference latency'])}; {over_ref} over Ts = {spec_ref:.3f} s")
    print(f"  resumed with a new reference {fig['reference resumed']}/"
          f"{fig['reference cycles']}: {_stats(fig['reference resume latency'])}")
    print(f"  {fig['commands']} commands, {fig['non_finite']} non-finite, "
          f"{fig['out_of_bounds']} out of bounds; exit code {fig['exit_code']}")
    return fig


def recording(n_clean: int, n_kill: int) -> dict:
    from bench.faults.recording import recording_campaign

    started = time.monotonic()
    fig = recording_campaign(n_clean, n_kill)
    fig["seconds"] = time.monotonic() - started
    ends = fig["endings"]
    print(f"\nclean stops (SIGINT at random times, {ends.get('orchestrated', 0)} orchestrated, "
          f"{ends.get('simultaneous', 0)} simultaneous): {fig['clean ok']}/{fig['clean runs']} "
          f"complete bags with gap-free stamp grids from 0 and consistent counts; "
          f"{fig['incomplete']} incomplete, {fig['tracebacks']} tracebacks, "
          f"{fig['bad exit codes']} bad exit codes ({fig['seconds']:.0f} s)")
    lost = fig["lost wall seconds"]
    sim_lost = fig["lost sim seconds"]
    _print_kills(fig, lost, sim_lost)
    for p in fig["problems"][:10]:
        print(f"  run {p['run']} ({p['ending']}): {'; '.join(p['problems'])} {p['counts']}")
    if fig["problems"]:
        print(f"  (bags and logs kept in {fig['work_dir']})")
    return fig


def sigint(n: int) -> dict:
    from bench.faults.sigint import sigint_campaign

    fig = sigint_campaign(n)
    print(f"\nSIGINT to a busy lockstep mpc_node: {fig['clean']}/{fig['attempts']} exited 0 "
          f"within 2.5 s with the final safe command; {fig['ignored']} ignored (still running "
          f"5 s later, SIGKILLed), {fig['interrupted solves logged']} 'Solver interrupted' "
          f"logged; stop time {_stats(fig['stop seconds'])}")
    return fig


def corrupt(n: int) -> dict:
    from bench.faults.corrupt import corrupt_bag_campaign

    started = time.monotonic()
    fig = corrupt_bag_campaign(n)
    fig["seconds"] = time.monotonic() - started
    print(f"\ncorrupted bags ({n} copies of bags/sample: truncations, byte flips, absurd "
          f"lengths) through analyze: {fig['exit 0 (partial, warning)']} exit 0 (partial, with "
          f"warning), {fig['exit 2 (clean error)']} exit 2 (one-line error), "
          f"{fig['other exit']} other exit codes, {fig['exit 0 without warning']} silent, "
          f"{fig['tracebacks']} tracebacks, {fig['hangs']} hangs (10 s cap); slowest "
          f"{fig['max seconds']:.2f} s ({fig['seconds']:.0f} s)")
    for f in fig["failures"][:10]:
        print(f"  {f['case']}: {f['why']}: {f['stderr'][-200:]}")
    return fig


def _print_kills(fig: dict, lost: list, sim_lost: list) -> None:
    own, slowest, cpu = (_stats(fig.get(f"self first on disk{k} seconds", []))
                         for k in ("", " slowest topic", " slowest topic cpu"))
    print(f"recorder SIGKILL ({fig['hogs']} CPU hogs beside): {fig['kill ok']}/"
          f"{fig['kill runs']} bags readable with a gap-free prefix and loss <= "
          f"{fig['loss limit']} s; {fig['recovered']} reindexed complete, "
          f"{fig['readable elsewhere']} then read whole by rosbags and python mcap; lost "
          f"(first state missing from the bag, as a second subscriber received it -> kill, "
          f"wall): {_stats(lost)}"
          + (f", max {np.nanmax(sim_lost):.2f} s simulated" if sim_lost else "")
          + f"; kill - last message on disk (upper bound, includes pauses of the run): "
          f"{_stats(fig.get('kill after last on disk seconds', []))}"
          + f"; first message on disk after its reception, as the recorder measured it "
          f"(callback start -> return of write + flush to the OS page cache): the "
          f"recording's first {own}, each run's slowest topic {slowest} (its callback's CPU "
          f"time: {cpu}) "
          f"({fig.get('self first on disk missing', 0)} runs without the figure); as a separate "
          f"poller process saw it (5 ms polls, itself short of CPU): "
          f"{_stats(fig['first on disk seconds'])}; topics' tails beyond the shortest one "
          f"(reception span): {_stats(fig.get('tail skew seconds', []))}")


def kills(n: int) -> dict:
    from bench.faults.recording import recording_campaign

    started = time.monotonic()
    fig = recording_campaign(0, n, seed=6, hogs=HOGS)
    fig["seconds"] = time.monotonic() - started
    print()
    _print_kills(fig, fig["lost wall seconds"], fig["lost sim seconds"])
    print(f"  ({fig['seconds']:.0f} s)")
    for p in fig["problems"][:10]:
        print(f"  run {p['run']} ({p['ending']}): {'; '.join(p['problems'])} {p['counts']}")
    if fig["problems"]:
        print(f"  (bags and logs kept in {fig['work_dir']})")
    return fig


def interrupts(n: int, n_replay: int, n_early: int) -> dict:
    from bench.faults.common import SAMPLE_BAG
    from bench.faults.interrupt import (early_interrupt_campaign, interrupt_campaign,
                                        replay_interrupt_campaign)

    started = time.monotonic()
    early = early_interrupt_campaign(n_early)
    print(f"\nsignals to reproduce and replay 0-0.4 s after the wrapper's first line: "
          f"{early['signalled']} signalled ({early['finished first']} finished first): "
          f"{early['bad exit']} bad exit codes {early['codes']}, {early['tracebacks']} "
          f"tracebacks, {early['orphans']} orphans; spawn -> handlers installed (the "
          f"interpreter's start-up, unguarded) {_stats(early['unguarded seconds'])} "
          f"({time.monotonic() - started:.0f} s, load {os.getloadavg()[0]:.1f})")
    for p in early["problems"][:10]:
        print(f"  {p['who']} at {p['delay']} s: {'; '.join(p['problems'])}")
    started = time.monotonic()
    fig = interrupt_campaign(n)
    fig["seconds"] = time.monotonic() - started
    print(f"\nsignals to reproduce at random moments: {fig['signalled']} signalled "
          f"({fig['finished first']} finished first): {fig['orphans']} orphan processes, "
          f"{fig['unclosed bags']} unclosed bags, {fig['bad exit']} bad exit codes "
          f"{fig['codes']}, {fig['tracebacks']} tracebacks, {fig['over 5 s']} over 5 s; "
          f"signal -> last child gone {_stats(fig['children seconds'])}; signal -> "
          f"reproduce exited {_stats(fig['stop seconds'])} ({fig['seconds']:.0f} s)")
    for p in fig["problems"][:10]:
        print(f"  attempt {p['attempt']} (at {p['delay']} s): {'; '.join(p['problems'])}")
    if fig["problems"]:
        print(f"  (logs kept in {fig['work_dir']})")
    started = time.monotonic()
    rep = replay_interrupt_campaign(n_replay, SAMPLE_BAG)
    print(f"signals to replay --regression (bags/sample) 0-1 s after its mpc_node appeared: "
          f"{rep['signalled']} signalled ({rep['finished first']} finished first): "
          f"{rep['orphans']} orphan processes, {rep['bad exit']} bad exit codes {rep['codes']}, "
          f"{rep['tracebacks']} tracebacks, {rep['over 5 s']} over 5 s; signal -> last child "
          f"gone {_stats(rep['children seconds'])}; signal -> replay exited "
          f"{_stats(rep['stop seconds'])} ({time.monotonic() - started:.0f} s)")
    for p in rep["problems"][:10]:
        print(f"  at {p['delay']} s: {'; '.join(p['problems'])}")
    return {"early": early, "reproduce": fig, "replay": rep}


def stamps(n: int, n_flood: int, repeats: int = 1) -> dict:
    from bench.faults.stamps import (control_flood_campaign, flood_campaign, injection_campaign,
                                     measurement_flood_campaign, reference_flood_campaign)

    GAPS = "controller's controls lost (sequence gaps)"   # noqa: N806 - a key, not a constant
    started = time.monotonic()
    fig = injection_campaign(n, duration=max(4.0, n / 1250))
    fig.pop("log_tail")
    print(f"\nwrong stamps and senders: {fig['injected']} injected ({fig['sent']}; kinds "
          f"{fig['kinds']}) into a {fig['steps']}-step lockstep run: "
          f"{fig['reached the estimator']} reached the estimator, "
          f"{fig['reached the plant']} the plant; states bit-identical "
          f"to the clean run: {fig['states bit-identical']}; mpc_node counted (stop summary) "
          f"measurements {fig['mpc measurement rejections']}, references "
          f"{fig['mpc reference rejections']} (last MpcStatus {fig['mpc status']}); sim_node "
          f"counted {fig['sim rejections']}, {fig['foreign controls lost (sequence gaps)']} "
          f"foreign controls lost (sequence gaps), "
          f"controller's commands lost (sequence gaps; clean, dirty) "
          f"{fig[GAPS]}; run tokens (earlier, clean, "
          f"dirty) {fig['tokens (earlier, clean, dirty)']}; exit codes sim "
          f"{fig['sim exit codes']} (hung {fig['sim hung']}), mpc {fig['mpc exit codes']}, "
          f"tracebacks "
          f"{fig['tracebacks']} ({time.monotonic() - started:.0f} s)")
    flood = flood_campaign(n_flood)
    flood.pop("log_tail")
    print(f"measurement flood: {flood['sent']} sent in {flood['publish seconds']:.2f} s, "
          f"{flood['answered']} answered, {flood['lost (MpcStatus)']} counted lost "
          f"(MpcStatus.messages_lost_total), node alive: {flood['alive']}")
    controls = []
    for size in [n_flood] * repeats + ([10 * n_flood] * repeats if repeats > 1 else []):
        c = control_flood_campaign(size)
        controls.append(c)
        print(f"foreign control flood into a lockstep run: {c['sent']} sent in "
              f"{c['publish seconds']:.2f} s, {c['sim rejected']} rejected "
              f"({c['sim rejected foreign']} foreign), "
              f"{c['foreign controls lost (sequence gaps)']} counted lost (the flooder's "
              f"sequence gaps), {c['not accounted']} not accounted of the "
              f"{c['numbered up to the last arrival']} up to the last that arrived "
              f"({c['sent'] - c['accounted']} of the {c['sent']} not accounted); controller's "
              f"commands lost (sequence gaps) {c[GAPS]}; run bit-identical: "
              f"{c['states bit-identical']}, sim exit codes (clean, flooded) "
              f"{c['sim exit codes']}, hung {c['sim hung']}; flooded runs flown "
              f"{c['flooded runs']} (flood during the run: {c['flood during the run']})")
    sensors = []
    for size in [n_flood] * repeats + ([10 * n_flood] * repeats if repeats > 1 else []):
        m = measurement_flood_campaign(size)
        sensors.append(m)
        print(f"foreign measurement flood into a lockstep run: {m['sent']} sent in "
              f"{m['publish seconds']:.2f} s, {m['mpc rejected foreign']} rejected as foreign "
              f"by mpc_node, {m['mpc foreign measurements lost (sequence gaps)']} counted "
              f"lost (the flooder's sequence gaps), {m['not accounted']} not accounted of the "
              f"{m['numbered up to the last arrival']} up to the last that arrived; "
              f"re-sent by the sim / repeated answers dropped "
              f"{m['sim re-sent, repeated answers dropped']}, answered again by mpc_node "
              f"{m['mpc answered again']}; run bit-identical: "
              f"{m['states bit-identical']}, sim exit codes (clean, flooded) "
              f"{m['sim exit codes']} (3: lockstep timeout), mpc_node alive {m['mpc alive']}; "
              f"flooded runs flown {m['flooded runs']}")
    r = reference_flood_campaign(n_flood)
    r.pop("log_tail")
    print(f"reference flood (revisions 1..n of one reference): {r['sent']} sent in "
          f"{r['publish seconds']:.2f} s, {r['taken']} taken, {r['rejected']} rejected, "
          f"{r['lost (MpcStatus)']} counted lost (skipped revisions), {r['accounted']} "
          f"accounted; last revision in use: {r['last revision taken']}; node alive: "
          f"{r['alive']}")
    return {"injection": fig, "flood": flood, "control floods": controls,
            "measurement floods": sensors, "reference flood": r}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="the full counts of issue 8")
    parser.add_argument("--only", default=",".join(CAMPAIGNS),
                        help=f"comma-separated subset of {CAMPAIGNS}")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--kills", type=int, metavar="N",
                        help="recorder SIGKILLs of the 'kills' campaign (default: CI share, "
                        "--full: 100)")
    args = parser.parse_args()
    wanted = [c.strip() for c in args.only.split(",") if c.strip()]
    unknown = sorted(set(wanted) - set(CAMPAIGNS))
    if unknown:
        parser.error(f"unknown campaign(s) {unknown}; known: {CAMPAIGNS}")

    _setup_paths()
    from quad_mpc.ros.dds import configure_dds

    configure_dds()   # loopback-only profile, inherited by every node this script starts
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
    from bench.faults.common import CI

    counts = dict(FULL if args.full else {"properties": 500, **CI, "loaded_kills": CI["kills"]})
    if args.kills is not None:
        counts["loaded_kills"] = args.kills
    print(f"reliability campaigns ({'full' if args.full else 'CI share'}), "
          f"{datetime.now():%Y-%m-%d %H:%M}, ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
          f"{os.cpu_count()} CPUs")
    figures = {}
    if "properties" in wanted:
        figures["properties"] = properties(counts["properties"])
    if "malformed" in wanted:
        figures["malformed"] = malformed(counts["malformed"])
    if "dropouts" in wanted:
        figures["dropouts"] = dropouts(counts["dropouts"])
    if "recording" in wanted:
        figures["recording"] = recording(counts["clean_stops"], counts["kills"])
    if "sigint" in wanted:
        figures["sigint"] = sigint(counts["sigint"])
    if "corrupt" in wanted:
        figures["corrupt"] = corrupt(counts["corrupt_bags"])
    if "kills" in wanted:
        figures["kills"] = kills(counts["loaded_kills"])
    if "interrupts" in wanted:
        figures["interrupts"] = interrupts(counts["interrupts"], counts["replay_interrupts"],
                                          counts["early_interrupts"])
    if "stamps" in wanted:
        figures["stamps"] = stamps(counts["stamps"], counts["flood"], 5 if args.full else 1)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
