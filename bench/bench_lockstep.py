"""Real-time factor of the lockstep ROS loop vs the in-process loop (printed, not asserted).

    scripts/run.sh python bench/bench_lockstep.py [--duration 20]

For the fast configuration (control at 50 Hz) and the paper's (4 Hz), plant RK4 at 1 kHz, the
recorder on: the RTF of the run itself (simulated time / wall time from the sim's "starting the
run" to "run ended" log lines, i.e. without process start-up), the RTF including start-up, and the
in-process loop's RTF on one core.
"""

from __future__ import annotations

import argparse
import re
import statistics
import tempfile
from datetime import datetime
from pathlib import Path

from quad_mpc import closed_loop
from quad_mpc.ros import launch
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

_STAMP = re.compile(r"\[INFO\] \[(\d+\.\d+)\] \[(?:[\w.]+\.)?sim_node\]: "
                    r"(controller connected|run ended)")   # logger: <namespace>.sim_node


def _run_window(log: Path) -> float:
    times = [float(m.group(1)) for m in _STAMP.finditer(log.read_text())]
    return times[-1] - times[0] if len(times) >= 2 else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--presets", default="fast,paper", help="comma-separated presets")
    parser.add_argument("--repeat", type=int, default=1,
                        help="runs per preset; the median is printed (the machine is noisy)")
    args = parser.parse_args()
    import os
    executor = os.environ.get("QUAD_MPC_EXECUTOR", "events")
    print(f"lockstep benchmark, circle, {args.duration:.0f} s simulated, executor {executor}, "
          f"{datetime.now():%Y-%m-%d %H:%M}")
    print(f"{'config':8s} {'control':>8s} {'ROS RTF (run)':>14s} {'ROS RTF (total)':>16s} "
          f"{'in-process RTF':>15s}")
    for preset in args.presets.split(","):
        s = reproduce._variant(Scenario.load("circle"), f"bench_{preset}", preset, 0.1,
                               duration=args.duration)
        sim = s.n_steps * s.control_period
        runs, totals, in_process = [], [], []
        for _ in range(max(1, args.repeat)):
            with tempfile.TemporaryDirectory() as tmp:
                run = launch.run_ros(s, Path(tmp) / "bag")
                runs.append(sim / _run_window(run.logs / "sim_node.log"))
                totals.append(sim / run.wall_time)
            in_process.append(sim / closed_loop.run(s).wall_time)
        spread = f"  (runs: {', '.join(f'{r:.1f}' for r in runs)})" if len(runs) > 1 else ""
        print(f"{preset:8s} {1 / s.control_period:6.0f} Hz {statistics.median(runs):13.1f}x "
              f"{statistics.median(totals):15.1f}x {statistics.median(in_process):14.1f}x"
              f"{spread}")


if __name__ == "__main__":
    main()
