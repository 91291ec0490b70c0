"""Do the two QP backends fly the same closed loop? Table 2 in process, OSQP vs DAQP.

    scripts/run.sh python bench/bench_backends.py [--quick]

For every Table 2 case (the paper's three trajectories, paper and fast configuration, with and
without the input disturbance) the in-process run (``quad_mpc.closed_loop.run``) is flown with
``mpc.solver: osqp`` (the configured tolerances), ``daqp`` and OSQP solved to rounding
(eps 1e-9, polished). Printed per case: the RMSE per axis with OSQP, the largest RMSE difference
and the largest applied-input difference of DAQP from OSQP and from the tight OSQP, the wall
times and the non-OK steps, and which backend the preset uses by default (config/fast.yaml:
daqp, config/paper.yaml: osqp). The target is the same RMSE to 1e-6 m.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc import closed_loop  # noqa: E402
from quad_mpc.tools import reproduce  # noqa: E402

#: OSQP solved to rounding: what an exact QP solution gives.
TIGHT = dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=200000, polishing=True)
TARGET_RMSE_DIFF = 1e-6


def _rmse(run) -> np.ndarray:
    t = run.t_ns * 1e-9
    ref = run.references[0].trajectory.sample_many(t).position
    return np.sqrt(np.mean((run.states[:, :3] - ref) ** 2, axis=0))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 s runs instead of full ones")
    args = parser.parse_args(argv)
    print(f"{'case':<28} {'RMSE x/y/z, OSQP [m]':>30}  {'DAQP-OSQP: RMSE':>15} {'|du|':>8}  "
          f"{'DAQP-tight: RMSE':>16} {'|du|':>8}  {'wall OSQP/DAQP [s]':>18}  non-OK")
    worst = worst_tight = 0.0
    for case in reproduce.build_cases(False, args.quick, []):
        s = case.scenario
        runs = {"osqp": closed_loop.run(s.with_mpc(solver="osqp")),
                "daqp": closed_loop.run(s.with_mpc(solver="daqp")),
                "tight": closed_loop.run(s.with_mpc(solver="osqp", **TIGHT))}
        rmse = {k: _rmse(r) for k, r in runs.items()}
        u = {k: np.array(r.controls) for k, r in runs.items()}
        d_osqp = float(np.abs(rmse["daqp"] - rmse["osqp"]).max())
        d_tight = float(np.abs(rmse["daqp"] - rmse["tight"]).max())
        worst = max(worst, d_osqp)
        worst_tight = max(worst_tight, d_tight)
        bad = [sum(st != "ok" for st in runs[k].status.solver_status) for k in ("osqp", "daqp")]
        err = "".join(f" {k}: {r.error[:40]}" for k, r in runs.items() if r.error)
        print(f"{s.name + ' (' + s.mpc_config().solver + ')':<28} "
              f"{' '.join(f'{v:9.6f}' for v in rmse['osqp']):>30}  "
              f"{d_osqp:15.1e} {np.abs(u['daqp'] - u['osqp']).max():8.1e}  "
              f"{d_tight:16.1e} {np.abs(u['daqp'] - u['tight']).max():8.1e}  "
              f"{runs['osqp'].wall_time:8.2f}/{runs['daqp'].wall_time:<8.2f}  "
              f"{bad[0]}/{bad[1]}{err}", flush=True)
    print(f"largest RMSE difference DAQP - OSQP: {worst:.1e} m (target <= "
          f"{TARGET_RMSE_DIFF:.0e} m: {'met' if worst <= TARGET_RMSE_DIFF else 'NOT met'}); "
          f"DAQP - OSQP solved to rounding: {worst_tight:.1e} m")


if __name__ == "__main__":
    main()
