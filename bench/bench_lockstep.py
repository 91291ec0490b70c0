"""Real-time factor of the lockstep ROS loop vs the in-process loop (printed, not asserted).

    scripts/run.sh python bench/bench_lockstep.py [--duration 30] [--repeat 3]

For the fast configuration (control at 50 Hz) and the paper's (4 Hz), plant RK4 at 1 kHz, the
recorder on, the circle with the paper's input disturbance, each run through the four node
processes (``quad_mpc.ros.launch.run_ros``), median of ``--repeat`` runs:

* the RTF of the run itself: simulated time / wall time from the sim's "starting the run" to
  its "run ended" log lines (target >= 20x at 50 Hz);
* the start-up: wall time from ``run_ros`` being called to "starting the run" (target <= 1 s).
  The runs fly in one :class:`~quad_mpc.ros.process.NodePool` (as ``reproduce`` does): the first
  starts the four processes (imports, DDS participants, discovery: "cold"), the others reuse
  them (new nodes, the start handshake: "warm"); ``--fresh`` starts new processes every run.
  The stop: from "run ended" to ``run_ros`` returning (every node stopped, the bag closed);
  and the RTF including both;
* the CPU time of each node process per control step during the run (all its threads, from
  /proc/<pid>/task/*/schedstat, nanosecond resolution), of which the four busiest thread names
  ("main" runs the node's callbacks, the others are rclpy's and Fast DDS's), and the messages
  per control step on each topic (counted in the bag: the recorder records every topic of the
  graph), with each topic's publisher;
* the in-process loop's RTF on one core (``quad_mpc.closed_loop.run``, CPU time).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

from quad_mpc import closed_loop
from quad_mpc.bag import BagReader
from quad_mpc.ros import launch
from quad_mpc.ros.process import NodePool
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

#: Targets of issue "Speed" (printed beside the figures).
TARGET_RUN_RTF_50HZ = 20.0
TARGET_STARTUP_S = 1.0

_STAMP = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[(?:[\w.]+\.)?sim_node\]: "
                    r"(controller connected|run ended)")   # logger: <namespace>.sim_node
#: Who publishes each topic (the messages per control step are attributed to it).
PUBLISHER = {"/quad/state": "sim", "/quad/odom": "sim", "/clock": "sim",
             "/quad/measurement": "sim", "/quad/run_config": "sim", "/quad/control": "mpc",
             "/quad/mpc/status": "mpc", "/quad/mpc/predicted_path": "mpc",
             "/quad/controller_ready": "mpc", "/quad/reference": "reference",
             "/quad/reference_path": "reference", "/quad/setpoint": "reference",
             "/tf": "sim", "/tf_static": "sim", "/quad/markers": "sim+mpc+reference",
             "/diagnostics": "every node"}
NODE_NAMES = {"sim_node": "sim", "mpc_node": "mpc", "reference_node": "reference",
              "recorder_node": "recorder"}


def thread_cpu_ns(pid: int) -> dict[str, int] | None:
    """CPU time [ns] of the threads of process ``pid`` so far, summed by thread name ("main"
    for the thread that runs the node's callbacks; the others are rclpy's and Fast DDS's:
    receive, event, flow-control threads...); None once the process is gone."""
    out: dict[str, int] = {}
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return None
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                value = int(f.read().split()[0])
            with open(f"/proc/{pid}/task/{task}/comm") as f:
                name = "main" if task == str(pid) else f.read().strip()
        except (FileNotFoundError, ProcessLookupError, ValueError):
            continue
        out[name] = out.get(name, 0) + value
    return out


def cpu_ns(pid: int) -> int | None:
    """CPU time [ns] of every thread of process ``pid`` so far (None once it is gone)."""
    threads = thread_cpu_ns(pid)
    return None if threads is None else sum(threads.values())


class CpuSampler:
    """Samples the node processes' CPU times every ``period`` s on a thread, with the wall
    clock of each sample (``time.time()``, the clock of the nodes' log lines)."""

    def __init__(self, period: float = 0.01) -> None:
        self.period = period
        self.pids: dict[str, int] = {}
        self.samples: dict[str, list[tuple[float, dict[str, int]]]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def monitor(self, procs) -> None:
        """run_ros's monitor callback: learn the pids."""
        for name, p in procs.items():
            self.pids.setdefault(name, p.pid)

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.time()
            for name, pid in list(self.pids.items()):
                value = thread_cpu_ns(pid)
                if value is not None:
                    self.samples.setdefault(name, []).append((now, value))
            self._stop.wait(self.period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def cpu_between(self, name: str, t0: float, t1: float) -> float:
        """CPU seconds of ``name`` between wall times t0 and t1 (nearest samples inside)."""
        threads = self.threads_between(name, t0, t1)
        return sum(threads.values()) if threads else float("nan")

    def threads_between(self, name: str, t0: float, t1: float) -> dict[str, float]:
        """CPU seconds of each thread name of ``name`` between wall times t0 and t1."""
        pts = self.samples.get(name, [])
        inside = [(t, c) for t, c in pts if t0 <= t <= t1]
        if len(inside) < 2:
            return {}
        (ta, ca), (tb, cb) = inside[0], inside[-1]
        # Scale the sampled span up to the whole window (the edges are < period apart).
        scale = 1e-9 * (t1 - t0) / max(tb - ta, 1e-9)
        return {k: (v - ca.get(k, 0)) * scale for k, v in cb.items()}


def run_once(scenario: Scenario, pool: NodePool | None = None) -> dict:
    """One lockstep run: RTF of the run and with start-up, start-up, stop, CPU and messages
    per control step (``pool``: its served processes fly it)."""
    steps = scenario.n_steps
    sim = steps * scenario.control_period
    sampler = CpuSampler()
    warm = pool is not None and pool.warm(launch.NODES)
    with tempfile.TemporaryDirectory() as tmp:
        called = time.time()
        run = launch.run_ros(scenario, Path(tmp) / "bag", monitor=sampler.monitor, pool=pool)
        returned = time.time()
        sampler.stop()
        if not run.ok:
            raise SystemExit(f"run failed: exit codes {run.exit_codes} (logs {run.logs})")
        stamps = [float(m.group(1)) for m in _STAMP.finditer(
            (run.logs / "sim_node.log").read_text())]
        start, end = stamps[0], stamps[-1]
        counts = BagReader(run.bag_dir).counts
    cpu = {NODE_NAMES[n]: sampler.cpu_between(n, start, end) / steps for n in NODE_NAMES}
    threads = {NODE_NAMES[n]: {k: v / steps for k, v in sampler.threads_between(
        n, start, end).items()} for n in NODE_NAMES}
    return {"warm": warm, "run_rtf": sim / (end - start), "total_rtf": sim / run.wall_time,
            "startup": start - called, "stop": returned - end,
            "wall_per_step": (end - start) / steps, "cpu": cpu, "threads": threads,
            "messages": {t: c / steps for t, c in counts.items()}}


def in_process_rtf(scenario: Scenario) -> float:
    """Simulated time / CPU time of the in-process run (one core)."""
    c0 = time.process_time()
    closed_loop.run(scenario)
    return scenario.n_steps * scenario.control_period / (time.process_time() - c0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--presets", default="fast,paper", help="comma-separated presets")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs per preset; medians are printed (the machine is noisy)")
    parser.add_argument("--fresh", action="store_true",
                        help="new node processes for every run (no NodePool)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        pool = None if args.fresh else NodePool(Path(tmp) / "servers")
        try:
            _report(args, pool)
        finally:
            if pool is not None:
                pool.close()


def _report(args: argparse.Namespace, pool: NodePool | None) -> None:
    executor = os.environ.get("QUAD_MPC_EXECUTOR", "events")
    print(f"lockstep benchmark, circle, {args.duration:.0f} s simulated, executor {executor}, "
          f"{datetime.now():%Y-%m-%d %H:%M}, load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} CPUs", flush=True)
    for preset in args.presets.split(","):
        s = reproduce._variant(Scenario.load("circle"), f"bench_{preset}", preset, 0.1,
                               duration=args.duration)
        runs = [run_once(s, pool) for _ in range(max(1, args.repeat))]
        local = statistics.median(in_process_rtf(s) for _ in range(max(1, args.repeat)))
        med = {k: statistics.median(r[k] for r in runs)
               for k in ("run_rtf", "total_rtf", "startup", "stop", "wall_per_step")}
        hz = 1.0 / s.control_period
        mark = ""
        if abs(hz - 50.0) < 1e-9:
            mark = " (target >= %.0fx: %s)" % (TARGET_RUN_RTF_50HZ, "met" if med["run_rtf"]
                                               >= TARGET_RUN_RTF_50HZ else "NOT met")
        print(f"\n{preset} ({hz:.0f} Hz control, {s.mpc_config().solver}): "
              f"ROS RTF of the run {med['run_rtf']:.1f}x{mark}; runs: "
              + ", ".join(f"{r['run_rtf']:.1f}" for r in runs))
        warm = [r["startup"] for r in runs if r["warm"]]
        cold = [r["startup"] for r in runs if not r["warm"]]
        startup = statistics.median(warm or cold)
        kind = "warm (served processes)" if warm else "fresh processes"
        print(f"  start-up {startup:.2f} s, {kind} (target <= {TARGET_STARTUP_S:.0f} s: "
              f"{'met' if startup <= TARGET_STARTUP_S else 'NOT met'})"
              + (f"; cold (processes started) {statistics.median(cold):.2f} s" if warm and cold
                 else "") + f"; stop {med['stop']:.2f} s; RTF including both "
              f"{med['total_rtf']:.1f}x; in-process RTF (one core) {local:.1f}x")
        cpu = {k: statistics.median(r["cpu"][k] for r in runs) for k in runs[0]["cpu"]}
        print("  CPU per control step [us]: " + ", ".join(
            f"{k} {v * 1e6:.0f}" for k, v in cpu.items())
              + f"; sum {sum(cpu.values()) * 1e6:.0f}, wall per step "
                f"{med['wall_per_step'] * 1e6:.0f}")
        parts = []
        for node in runs[0]["threads"]:
            names = {k for r in runs for k in r["threads"][node]}
            med_t = {k: statistics.median(r["threads"][node].get(k, 0.0) for r in runs)
                     for k in names}
            top = sorted(med_t.items(), key=lambda kv: -kv[1])[:4]
            parts.append(f"{node}: " + ", ".join(f"{k} {v * 1e6:.0f}" for k, v in top))
        print("  of which by thread [us]: " + "; ".join(parts))
        msgs = {t: statistics.median(r["messages"].get(t, 0.0) for r in runs)
                for t in sorted(runs[0]["messages"])}
        by_node: dict[str, list[str]] = {}
        for t, v in msgs.items():
            by_node.setdefault(PUBLISHER.get(t, "?"), []).append(f"{t} {v:.2f}")
        print("  messages per control step (bag): " + "; ".join(
            f"{node}: " + ", ".join(items) for node, items in by_node.items()), flush=True)


if __name__ == "__main__":
    sys.exit(main())
