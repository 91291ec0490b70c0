"""Benchmark: the controller step of the LTV MPC (and the NMPC) on the envelope configuration.

Flies cells of the flight envelope (``reproduce --envelope``: radius-2 m circle, three periods
from rest, ``config/envelope.yaml``) in process and times every ``pipeline.step`` (EKF update +
re-linearization + exact discretization + condensed QP on DAQP, or the NLP on IPOPT) with
``time.perf_counter`` (wall) and ``time.thread_time`` (CPU: without the time the thread was
preempted, so it shows how much of a wall-time tail is other load). Printed beside the target:
LTV step p99 <= 2 ms (50 Hz with margin in real-time mode). The NMPC is the optimality
reference, not a real-time controller: its figures are printed without a target.

    scripts/run.sh python bench/bench_envelope.py            # LTV on all 10 cells, NMPC on one
    scripts/run.sh python bench/bench_envelope.py --quick    # LTV at 1 and 3 rad/s, no NMPC
    scripts/run.sh python bench/bench_envelope.py --nmpc-all # NMPC on all 10 cells too (slow)
    scripts/run.sh python bench/bench_envelope.py --quick --parts   # where the LTV step's time goes

Numbers depend on the machine and its load (printed first); docs/controller.md lists what was
measured.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # per core, as bench/bench_all.py

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc.pipeline import ControlPipeline  # noqa: E402
from quad_mpc.tools.reproduce.envelope import OMEGAS, PLANTS, Cell, cell_scenario  # noqa: E402
from quad_sim.simulator import Simulator  # noqa: E402

#: LTV step time target at p99 [s].
TARGET_P99 = 2e-3
NS = 1_000_000_000


def time_cell(cell: Cell) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall and CPU time of every pipeline step of ``cell`` [s], and its fallback steps (the
    loop of :func:`quad_mpc.closed_loop.run`, timed around ``pipeline.step``)."""
    s = cell_scenario(cell)
    cfg = s.mpc_config()
    pipe = ControlPipeline(s.vehicle, cfg, s.estimator_config(), s.sensor_indices,
                           deterministic=True)
    ref = s.build_reference()
    ts = int(round(cfg.Ts * NS))
    sim = Simulator(s.build_plant(), s.build_sensor(), s.initial_state, ts,
                    int(round(s.output_dt * NS)), duration_ns=s.n_steps * ts)
    wall, cpu, fallbacks = [], [], 0
    m = sim.measure()
    while m is not None:
        w0, c0 = time.perf_counter(), time.thread_time()
        res = pipe.step(m.t_ns * 1e-9, m.y, ref).result
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
        fallbacks += int(res.fallback)
        m = sim.advance(res.u).measurement
    return np.array(wall), np.array(cpu), fallbacks


def report(model: str, cells: list[Cell], target: float | None) -> None:
    """Time ``cells`` and print per cell and over all of them."""
    print(f"\n=== mpc.model {model}, config/envelope.yaml (N = 30, Ts = 20 ms), "
          f"{len(cells)} cell(s)")
    print(f"  {'cell':<22} {'steps':>5} {'wall p50':>9} {'p99':>7} {'max':>7} "
          f"{'cpu p50':>8} {'p99':>7} {'fallback':>8}  [ms]")
    walls, cpus = [], []
    for c in cells:
        wall, cpu, fb = time_cell(c)
        walls.append(wall)
        cpus.append(cpu)
        print(f"  {c.plant + ' ' + format(c.omega, 'g') + ' rad/s':<22} {wall.size:5d} "
              f"{np.percentile(wall, 50) * 1e3:9.3f} {np.percentile(wall, 99) * 1e3:7.3f} "
              f"{wall.max() * 1e3:7.2f} {np.percentile(cpu, 50) * 1e3:8.3f} "
              f"{np.percentile(cpu, 99) * 1e3:7.3f} {fb:8d}", flush=True)
    wall, cpu = np.concatenate(walls), np.concatenate(cpus)
    p99, cpu99 = np.percentile(wall, 99), np.percentile(cpu, 99)
    line = (f"  all cells: step p50 {np.percentile(wall, 50) * 1e3:.3f} ms, p99 "
            f"{p99 * 1e3:.3f} ms wall ({cpu99 * 1e3:.3f} ms CPU) over {wall.size} steps")
    if target is not None:
        line += (f"; target p99 <= {target * 1e3:.0f} ms: "
                 f"{'met' if p99 <= target else 'NOT met'} (wall), "
                 f"{'met' if cpu99 <= target else 'NOT met'} (CPU)")
    print(line)


def parts(cell: Cell) -> None:
    """p50 / p99 of each part of the LTV step on ``cell`` (wall time of the wrapped calls)."""
    from quad_mpc.ekf import ExtendedKalmanEstimator
    from quad_mpc.mpc.ltv import LtvController
    from quad_mpc.mpc.ltv_dense import CondensedLtvQp
    from quad_mpc.mpc.tracking import TrackingTargets

    spent: dict[str, list[float]] = {}
    wrapped = [(TrackingTargets, "preview", "targets (preview)"),
               (LtvController, "discretized", "linearization + exact discretization"),
               (CondensedLtvQp, "solve", "condensed QP (condensing + solve)"),
               (CondensedLtvQp, "_daqp_solve", "  of which DAQP (steps with a bound)"),
               (ExtendedKalmanEstimator, "update", "EKF update")]
    originals = []
    for owner, name, label in wrapped:
        f = getattr(owner, name)
        originals.append((owner, name, f))

        def timed(*a, _f=f, _label=label, **k):
            t0 = time.perf_counter()
            out = _f(*a, **k)
            spent.setdefault(_label, []).append(time.perf_counter() - t0)
            return out

        setattr(owner, name, timed)
    try:
        wall, _, _ = time_cell(cell)
    finally:
        for owner, name, f in originals:
            setattr(owner, name, f)
    print(f"\n=== parts of the LTV step, {cell.plant} {cell.omega:g} rad/s (wall) [ms]")
    for _, _, label in wrapped:
        v = np.array(spent.get(label, [np.nan]))
        print(f"  {label:<38} p50 {np.percentile(v, 50) * 1e3:6.3f}  p99 "
              f"{np.percentile(v, 99) * 1e3:6.3f}  ({v.size} calls)")
    print(f"  {'whole step':<38} p50 {np.percentile(wall, 50) * 1e3:6.3f}  p99 "
          f"{np.percentile(wall, 99) * 1e3:6.3f}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="LTV at 1 and 3 rad/s only, no NMPC")
    parser.add_argument("--nmpc-all", action="store_true", help="NMPC on every cell")
    parser.add_argument("--parts", action="store_true",
                        help="also the time of each part of the LTV step at 3 rad/s")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    print(f"envelope step times, {time.strftime('%Y-%m-%d %H:%M')}, load average {load:.1f} on "
          f"{os.cpu_count()} CPUs, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    omegas = (OMEGAS[0], OMEGAS[-1]) if args.quick else OMEGAS
    report("ltv", [Cell("ltv", w, p) for p in PLANTS for w in omegas], TARGET_P99)
    if args.parts:
        parts(Cell("ltv", OMEGAS[-1], "nominal"))
    if not args.quick:
        nmpc = ([Cell("nmpc", w, p) for p in PLANTS for w in OMEGAS] if args.nmpc_all
                else [Cell("nmpc", OMEGAS[-1], "nominal")])
        report("nmpc", nmpc, None)


if __name__ == "__main__":
    main()
