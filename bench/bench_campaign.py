"""Campaign throughput: runs/s on 1 and 2 Dask workers (scaling efficiency) and the wall time
of a many-run campaign on this machine (printed, never asserted).

    scripts/run.sh python bench/bench_campaign.py            # 40 runs per measurement
    scripts/run.sh python bench/bench_campaign.py --runs 1000 --only 2   # a 1,000-run campaign

Each run is the paper circle in the fast configuration, 5 s simulated, a different seed and
mass factor per run, through the campaign's own worker function on a LocalCluster bound to
127.0.0.1 (the path ``campaign run`` takes; nothing is cached here).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quad_mpc.scenario import Scenario  # noqa: E402
from quad_mpc.tools.campaign.execute import cluster, execute_one  # noqa: E402


def mappings(n: int) -> list[dict]:
    base = Scenario.load("circle").to_mapping()
    out = []
    for k in range(n):
        m = dict(base, name=f"bench_{k}", duration=5.0, seed=k)
        m["controller"] = {"preset": "fast"}
        m["plant"] = dict(m.get("plant") or {}, mismatch={"mass": 0.8 + 0.4 * k / max(1, n - 1)})
        out.append(m)
    return out


def measure(workers: int, runs: int) -> float:
    """Wall seconds of ``runs`` runs on ``workers`` single-threaded workers (after warm-up)."""
    tasks = mappings(runs)
    with cluster(jobs=workers) as client:
        client.gather(client.map(execute_one, tasks[:workers], pure=False))   # imports, JIT
        start = time.perf_counter()
        results = client.gather(client.map(execute_one, tasks, pure=False, key=[
            f"bench-{workers}-{k}" for k in range(runs)]))
        wall = time.perf_counter() - start
    lost = sum(1 for r in results if r.get("verdict") == "lost")
    print(f"{workers} worker(s): {runs} runs in {wall:.1f} s = {runs / wall:.2f} runs/s"
          + (f" ({lost} lost)" if lost else ""))
    return wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=40, help="runs per measurement")
    parser.add_argument("--only", type=int, choices=(1, 2), help="measure one worker count")
    args = parser.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    print(f"campaign throughput, {os.cpu_count()} CPUs, {args.runs} runs of 5 s simulated "
          f"(paper circle, fast configuration)")
    walls = {w: measure(w, args.runs) for w in ((args.only,) if args.only else (1, 2))}
    if len(walls) == 2:
        eff = walls[1] / (2 * walls[2])
        print(f"scaling 1 -> 2 workers: {walls[1] / walls[2]:.2f}x, efficiency {eff:.0%}")
    best = min(walls.items(), key=lambda kv: kv[1])
    how = ("measured" if args.runs == 1000 else
           f"scaled from {args.runs} runs; --runs 1000 --only 2 measures it")
    print(f"a 1,000-run campaign of such runs: {1000 * best[1] / args.runs / 60:.1f} min on "
          f"{best[0]} worker(s) ({how})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
