"""Phase timeline of ``reproduce`` (what ``make demo`` runs): wall and CPU time of each flight,
analysis, in-process twin, sweep run, pool shutdown and report, also in its worker processes.

    scripts/run.sh python bench/bench_demo_phases.py [reproduce options, e.g. --out DIR]

The phases are timed by wrapping the functions that do them (no change to what runs); each
line is ``start end wall cpu phase run process``, in seconds since this script started, then
the totals per phase. State the load average beside any figure (other jobs inflate them all).
"""

from __future__ import annotations

import os

# As the ``reproduce`` entry point (quad_mpc.tools.entry): one BLAS thread, before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

T0 = time.time()
LOG = tempfile.NamedTemporaryFile("w", suffix=".events", delete=False).name


def _wrap(owner, name: str, label: str | None = None) -> None:
    fn = getattr(owner, name)

    def timed(*args, **kwargs):
        start, cpu = time.time(), time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            what = ""
            for a in args[:2]:
                what = getattr(getattr(a, "scenario", a), "name", "")
                if isinstance(what, str) and what:
                    break
            with open(LOG, "a") as fh:     # one line per call, also from the forked workers
                fh.write(f"{start - T0:.2f}\t{time.time() - T0:.2f}\t"
                         f"{time.process_time() - cpu:.2f}\t{label or name}\t{what}\t"
                         f"{os.getpid()}\n")

    setattr(owner, name, timed)


def main() -> int:
    from quad_mpc import closed_loop
    import quad_mpc.analysis as analysis
    from quad_mpc.ros import launch, process
    from quad_mpc.tools.reproduce import cli, runner

    imported = time.time() - T0
    _wrap(launch, "run_ros", "flight")
    _wrap(analysis, "extract", "bag extract")
    _wrap(closed_loop, "run", "in-process run")
    _wrap(runner, "analyse_flight", "analysis")
    _wrap(cli, "_write_outputs", "report")
    _wrap(process.NodePool, "close_all", "pools close")
    code = cli.main(sys.argv[1:])
    end = time.time() - T0
    rows = sorted((line.rstrip("\n").split("\t") for line in open(LOG)),
                  key=lambda r: float(r[0]))
    os.unlink(LOG)
    print(f"\nimports {imported:.2f} s; reproduce ended at {end:.2f} s; load average "
          f"{os.getloadavg()[0]:.1f} at the end")
    totals: dict[str, list[float]] = {}
    for start, stop, cpu, phase, what, pid in rows:
        wall = float(stop) - float(start)
        print(f"{float(start):7.2f} {float(stop):7.2f} wall {wall:6.2f} cpu {float(cpu):6.2f} "
              f"{phase:15s} {what:27s} {pid}")
        t = totals.setdefault(phase, [0, 0.0, 0.0])
        t[0] += 1
        t[1] += wall
        t[2] += float(cpu)
    for phase, (n, wall, cpu) in totals.items():
        print(f"total {phase:15s} n = {n:3.0f}  wall {wall:7.2f} s  cpu {cpu:7.2f} s")
    return code


if __name__ == "__main__":
    sys.exit(main())
