"""Fleet scaling: real-time factor against the number of vehicles (printed, never asserted).

    scripts/run.sh python bench/bench_fleet.py [--duration 5] [--graph 1,3,10]
                                               [--in-process 1,3,10,30,100]

Every vehicle flies the fast configuration (control at 50 Hz) for ``--duration`` simulated
seconds on one circle (radius 2 m, 4 m up), phase-shifted by 360/n degrees, starting at rest on
its first reference point (the layout of ``config/scenarios/fleet_circles.yaml``, for any n,
without its disturbance).

- graph: the fleet in lockstep through the ROS graph (:func:`quad_mpc.ros.launch.run_ros`: one
  fleet_node, per vehicle an mpc_node and a reference_node, one recorder recording every
  vehicle). "RTF run" is simulated time / wall time from fleet_node's "every vehicle is ready" to
  "fleet run ended"; "RTF w/ start" includes starting and stopping the processes; "max
  |RMSE - solo|" is the largest difference of a vehicle's RMSE from its solo in-process run
  (0: each vehicle flies its solo run). A run counts when fleet_node and the recorder ended
  normally; a node killed after the run for missing its stop grace is named above its row.
- in process: the vehicles' closed loops (:func:`quad_mpc.closed_loop.run`, the objects the nodes
  hold) one after another in this one process: the work of stepping them together on one clock,
  since no vehicle's step depends on another's. "RTF run" counts the loops' own time, "RTF w/
  start" also building each vehicle's controller, plant and reference.

"sim s/CPU s" is simulated vehicle-seconds per CPU second of every process involved (this one
in process; every node process through the graph), start-up included: unlike the real-time
factors it hardly depends on what else the machine runs.

Each row ends with the 1-minute load average (what ``uptime`` prints) taken when the row was
done; ``uptime`` itself is printed before and after the table. Judge rows by ratios taken in
one run: the figures scale with the machine and with what else runs on it.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import subprocess
import tempfile
import time
from pathlib import Path

from quad_mpc import closed_loop
from quad_mpc.analysis import evaluate, extract
from quad_mpc.fleet import Fleet
from quad_mpc.ros import launch

_STAMP = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[fleet_node\]: "
                    r"(every vehicle is ready|fleet run ended)")

#: The issue's target for the graph: 10 vehicles at >= 1x real time on 2 cores.
TARGET = "target: 10 vehicles through the graph >= 1x real time on 2 cores"


def _run_window(log: Path) -> float:
    times = [float(m.group(1)) for m in _STAMP.finditer(log.read_text())]
    return times[-1] - times[0] if len(times) >= 2 else float("nan")


def fleet_of(n: int, duration: float) -> Fleet:
    """``n`` vehicles on one circle, ``2 pi / n`` apart, each at rest on its first reference
    point, flying ``duration`` s in the fast configuration (seeds 1..n)."""
    circle = {"type": "circle", "radius": 2.0, "omega": 0.3, "altitude": 4.0}
    data = {"name": f"bench_fleet_{n}", "duration": duration, "controller": {"preset": "fast"},
            "trajectory": circle,
            "fleet": {f"uav{i + 1}": {"seed": i + 1,
                                      "trajectory": {"phase": 2.0 * math.pi * i / n}}
                      for i in range(n)}}
    for ns, scenario in Fleet.from_mapping(data):      # start on the first reference point
        p0 = scenario.build_trajectory().sample(0.0).position
        data["fleet"][ns[1:]]["plant"] = {"initial_state": [*map(float, p0), *[0.0] * 9]}
    return Fleet.from_mapping(data)


def in_process(fleet: Fleet) -> tuple[float, float, float, dict]:
    """(RTF of the loops, RTF with building, CPU seconds, the runs by namespace) of ``fleet``
    in process."""
    runs, loops = {}, 0.0
    start, cpu = time.perf_counter(), time.process_time()
    for ns, scenario in fleet:
        runs[ns] = closed_loop.run(scenario)
        loops += runs[ns].wall_time
    total, cpu = time.perf_counter() - start, time.process_time() - cpu
    sim = fleet.n_steps * fleet.control_period
    return sim / loops, sim / total, cpu, runs


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def through_graph(fleet: Fleet, solo: dict) -> tuple[float, float, float, float] | str:
    """(RTF of the run, RTF with start-up, CPU seconds of every node process, max |RMSE -
    solo|), or why the run failed."""
    with tempfile.TemporaryDirectory() as tmp:
        cpu = _children_cpu()
        run = launch.run_ros(fleet, Path(tmp) / "bag", timeout=1800)
        cpu = _children_cpu() - cpu      # launch waited for every node: all of them counted
        if run.exit_codes.get("fleet_node") != 0 or run.exit_codes.get("recorder_node") != 0:
            return f"failed: {run.exit_codes}"
        # The run and its bag are complete; a node that missed its stop grace (a loaded
        # machine) and was killed afterwards is named, not counted as a failed run.
        killed = [k for k, code in run.exit_codes.items() if code != 0]
        if killed:
            print(f"  ({len(fleet)} vehicles: killed after the run, past their stop "
                  f"grace: {', '.join(killed)})")
        window = _run_window(run.logs / "fleet_node.log")
        diff = 0.0
        for ns, _ in fleet:
            ros = evaluate(extract(run.bag_dir, ns)).to_json()["tracking"]
            alone = evaluate(solo[ns]).to_json()["tracking"]
            diff = max(diff, *(abs(ros[a]["rmse"] - alone[a]["rmse"]) for a in "xyz"))
    sim = fleet.n_steps * fleet.control_period
    return sim / window, sim / run.wall_time, cpu, diff


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def _sizes(text: str) -> list[int]:
    sizes = [int(v) for v in text.split(",") if v.strip()]
    if any(n < 1 for n in sizes):
        raise argparse.ArgumentTypeError(f"fleet sizes are positive integers, got {text!r}")
    return sizes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=5.0, help="simulated s per run")
    parser.add_argument("--graph", type=_sizes, default=[1, 3, 10],
                        help="fleet sizes through the ROS graph (comma-separated)")
    parser.add_argument("--in-process", type=_sizes, default=[1, 3, 10, 30, 100],
                        help="fleet sizes in process (comma-separated)")
    args = parser.parse_args()
    print(f"fleet scaling: fast configuration (50 Hz), {args.duration:g} s simulated per "
          f"vehicle, {os.cpu_count()} cores")
    print(f"before: {_uptime()}")
    print(f"{'':10} {'vehicles':>8} {'RTF run':>9} {'RTF w/ start':>13} {'steps/s':>9} "
          f"{'sim s/CPU s':>12} {'max |RMSE - solo|':>18} {'load1':>6}")
    solo: dict[int, dict] = {}
    try:
        for n in sorted(set(args.in_process) | set(args.graph)):
            fleet = fleet_of(n, args.duration)
            sim = fleet.n_steps * fleet.control_period
            rtf, rtf_all, cpu, solo[n] = in_process(fleet)
            if n in args.in_process:
                print(f"{'in process':10} {n:>8} {rtf:>8.2f}x {rtf_all:>12.2f}x "
                      f"{n * fleet.n_steps * rtf / sim:>9.0f} {n * sim / cpu:>12.2f} {'':>18} "
                      f"{os.getloadavg()[0]:>6.2f}", flush=True)
        for n in args.graph:
            fleet = fleet_of(n, args.duration)
            sim = fleet.n_steps * fleet.control_period
            row = through_graph(fleet, solo[n])
            if isinstance(row, str):
                print(f"{'graph':10} {n:>8} {row}", flush=True)
                continue
            rtf, rtf_all, cpu, diff = row
            print(f"{'graph':10} {n:>8} {rtf:>8.2f}x {rtf_all:>12.2f}x "
                  f"{n * fleet.n_steps * rtf / sim:>9.0f} {n * sim / cpu:>12.2f} {diff:>18.1e} "
                  f"{os.getloadavg()[0]:>6.2f}", flush=True)
    except KeyboardInterrupt:       # launch stopped every node before this arrived
        print("interrupted")
        raise SystemExit(130) from None
    print(f"after:  {_uptime()}")
    print(TARGET)


if __name__ == "__main__":
    main()
