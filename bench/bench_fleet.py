"""Real-time factor of a fleet in one graph vs the number of vehicles (printed, not asserted).

    scripts/run.sh python bench/bench_fleet.py [--duration 10] [--vehicles 1,2,3]

The first n vehicles of ``config/scenarios/fleet_circles.yaml`` (fast configuration, control at
50 Hz) fly ``--duration`` simulated seconds through the ROS graph (fleet_node, per vehicle an
mpc_node and a reference_node, one recorder). Printed per n: the RTF of the run itself
(simulated time / wall time from fleet_node's "starting the run" to "fleet run ended"), the RTF
including process start-up, controller steps per wall second, and the largest difference of a
vehicle's RMSE from its solo in-process run (0: each vehicle flies its solo run bit for bit).
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

from quad_mpc import closed_loop
from quad_mpc.analysis import evaluate, extract
from quad_mpc.fleet import Fleet, load_scenario
from quad_mpc.ros import launch

_STAMP = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[fleet_node\]: "
                    r"(every vehicle is ready|fleet run ended)")


def _run_window(log: Path) -> float:
    times = [float(m.group(1)) for m in _STAMP.finditer(log.read_text())]
    return times[-1] - times[0] if len(times) >= 2 else float("nan")


def fleet_of(n: int, duration: float) -> Fleet:
    """The first ``n`` vehicles of the example fleet, flying ``duration`` s."""
    example = load_scenario("fleet_circles")
    data = {"name": f"bench_fleet_{n}", "duration": duration, "controller": {"preset": "fast"},
            "fleet": {}}
    for ns, s in list(example)[:n]:
        data["fleet"][ns[1:]] = {
            "seed": s.seed, "trajectory": dict(s.trajectory),
            "plant": {"initial_state": list(s.initial_state),
                      "input_disturbances": [dict(d) for d in s.input_disturbances]}}
    return Fleet.from_mapping(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--vehicles", default="1,2,3", help="comma-separated fleet sizes")
    args = parser.parse_args()
    print(f"fleet in one graph, fast configuration (50 Hz), {args.duration:g} s simulated")
    print(f"{'vehicles':>8} {'RTF run':>9} {'RTF w/ start':>13} {'steps/s':>9} "
          f"{'max |RMSE - solo|':>18}")
    for n in (int(v) for v in args.vehicles.split(",")):
        fleet = fleet_of(n, args.duration)
        with tempfile.TemporaryDirectory() as tmp:
            run = launch.run_ros(fleet, Path(tmp) / "bag", timeout=900)
            if not run.ok:
                print(f"{n:>8} failed: {run.exit_codes} (logs in {run.logs})")
                continue
            window = _run_window(run.logs / "fleet_node.log")
            sim = fleet.n_steps * fleet.control_period
            diff = 0.0
            for ns, s in fleet:
                ros = evaluate(extract(run.bag_dir, ns)).to_json()["tracking"]
                solo = evaluate(closed_loop.run(s)).to_json()["tracking"]
                diff = max(diff, *(abs(ros[a]["rmse"] - solo[a]["rmse"]) for a in "xyz"))
        print(f"{n:>8} {sim / window:>8.2f}x {sim / run.wall_time:>12.2f}x "
              f"{n * fleet.n_steps / window:>9.0f} {diff:>18.1e}")


if __name__ == "__main__":
    main()
