"""Every speed figure of the controller and the plant, each beside its target, in one command.

    scripts/run.sh python bench/bench_all.py            # or: make bench
    scripts/run.sh python bench/bench_all.py --lockstep # also the ROS lockstep loop (slow)

Prints (figures are measured, never asserted; they depend on the machine and its load, so the
load average is printed first):

1. the controller step (estimator + MPC), fast configuration N = M = 30, for the OSQP and the
   DAQP backend and CVXPY (``bench/bench_controller.py --quick``): p50 <= 0.10 ms,
   p99 <= 0.25 ms, >= 20x faster than CVXPY at p50;
2. the in-process closed loop at 50 Hz (``quad_mpc.closed_loop.run``, the fast circle) for
   both backends: real-time factor per core (simulated time / CPU time of the process) and on
   the wall clock, target >= 100x per core;
3. the plant (``bench/bench_plant.py``);
4. the LTV MPC's step on the envelope configuration, at 1 and 3 rad/s, nominal and mismatched
   (``bench/bench_envelope.py --quick``): p99 <= 2 ms;
5. with ``--lockstep``, the ROS lockstep loop (``bench/bench_lockstep.py``).
"""

from __future__ import annotations

import os

# "Per core": one BLAS thread. OpenBLAS would otherwise spread the QP's small matrix-vector
# products over every CPU, costing more CPU than it saves wall time (set before numpy loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc import closed_loop  # noqa: E402
from quad_mpc.scenario import Scenario  # noqa: E402
from quad_mpc.tools import reproduce  # noqa: E402

#: In-process real-time factor per core at 50 Hz control.
TARGET_IN_PROCESS_RTF = 100.0


def in_process(duration: float, repeat: int) -> None:
    """Real-time factor of the in-process loop, fast configuration (50 Hz), both backends."""
    print(f"\n=== in-process closed loop, fast configuration (50 Hz control, 1 kHz RK4), "
          f"circle, {duration:.0f} s simulated, best of {repeat}")
    print(f"  {'backend':<7} {'RTF per core':>12} {'':7} {'RTF wall':>9}  (target >= "
          f"{TARGET_IN_PROCESS_RTF:.0f}x per core)")
    base = reproduce._variant(Scenario.load("circle"), "bench_fast", "fast", 0.1,
                              duration=duration)
    for solver in ("osqp", "daqp"):
        s = base.with_mpc(solver=solver)
        sim = s.n_steps * s.control_period
        cpu, wall = [], []
        for _ in range(max(1, repeat)):
            c0 = time.process_time()
            run = closed_loop.run(s)
            cpu.append(time.process_time() - c0)
            wall.append(run.wall_time)
        per_core = sim / min(cpu)
        mark = "met" if per_core >= TARGET_IN_PROCESS_RTF else "NOT met"
        print(f"  {solver:<7} {per_core:11.1f}x {mark:7} {sim / min(wall):8.1f}x"
              f"  (wall, median {sim / statistics.median(wall):.1f}x)", flush=True)


def script(name: str, *args: str) -> None:
    """Run another bench script of this directory (same interpreter, same environment)."""
    print(f"\n=== bench/{name} {' '.join(args)}", flush=True)
    subprocess.run([sys.executable, str(ROOT / "bench" / name), *args], check=True,
                   cwd=ROOT, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                       [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(
                           os.pathsep) if p])})


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0,
                        help="simulated seconds of the in-process runs (default 30)")
    parser.add_argument("--repeat", type=int, default=3, help="in-process runs per backend")
    parser.add_argument("--lockstep", action="store_true",
                        help="also the ROS lockstep loop (starts the four node processes)")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    print(f"speed figures, {time.strftime('%Y-%m-%d %H:%M')}, load average {load:.1f} on "
          f"{os.cpu_count()} CPUs (other load inflates every figure), OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}")
    script("bench_controller.py", "--quick", "--scenario", "circle")
    in_process(args.duration, args.repeat)
    script("bench_plant.py", "--repeats", "3", "--substeps", "2000")
    script("bench_envelope.py", "--quick")
    if args.lockstep:
        script("bench_lockstep.py", "--duration", "30", "--repeat", "3")


if __name__ == "__main__":
    main()
