"""Benchmark of the plant (prints figures; not a test).

Run from the repository root::

    PYTHONPATH=. /tmp/v0/bin/python bench/bench_plant.py

Reports the single-vehicle cost of one 1 ms RK4 sub-step (in long calls, and in calls of one
sub-step each) with the real-time factor, for the paper's configuration and with motor lag and
disturbances, with the Python loop and with the compiled sub-steps (quad_sim.kernel, numba;
the same states), the one-off cost of loading the compiled sub-steps in a fresh process, and
the batch throughput in vehicle-steps per second for 1, 100 and 10,000 vehicles. Figures are
the best of several repeats (least disturbed by other load).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time

import numpy as np

from quad_sim import dynamics
from quad_sim.batch import BatchPlant
from quad_sim.params import VehicleParams
from quad_sim.plant import COMPILE_AFTER, Plant, compiled_kernel

H = 1e-3   # internal RK4 step [s]


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _state() -> np.ndarray:
    x = np.zeros(12)
    x[[2, 6, 7, 8, 9, 10, 11]] = [-4.0, 0.05, -0.04, 0.3, 0.1, -0.1, 0.05]
    return x


def single(label: str, plant: Plant, substeps: int, repeats: int) -> tuple[str, float, float]:
    """Cost per sub-step [us] in one long call and in 1-sub-step calls."""
    x, u = _state(), dynamics.hover_input(plant.params) + [0.0, 0.01, -0.01, 0.001]
    long_call = _best(lambda: plant.step(x, u, substeps * H), repeats) / substeps

    def short_calls() -> None:
        for _ in range(substeps):
            plant.step(x, u, H)
    short = _best(short_calls, repeats) / substeps
    return label, long_call * 1e6, short * 1e6


def batch(n: int, repeats: int) -> float:
    """Vehicle-steps per second of BatchPlant for n vehicles."""
    rng = np.random.default_rng(0)
    plant = BatchPlant(VehicleParams(), H, n)
    X = np.tile(_state(), (n, 1))
    X[:, 6:12] += rng.uniform(-0.05, 0.05, (n, 6))
    U = dynamics.hover_input(VehicleParams()) + rng.uniform(-0.01, 0.01, (n, 4))
    substeps = max(20, min(2000, 200_000 // n))
    t = _best(lambda: plant.step(X, U, substeps * H), repeats)
    return n * substeps / t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--substeps", type=int, default=5000)
    args = parser.parse_args()

    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, dt_internal = {H * 1e3:g} ms")
    lag = VehicleParams(motor_time_constant=0.02)
    disturbances = [{"kind": "constant", "value": 0.1},
                    {"kind": "white", "std": [0.1, 0.01, 0.01, 0.001], "period": 0.01}]
    wind = [{"kind": "random_gusts", "max_force": [1, 1, 0.2], "interval": 2.0,
             "duration": 1.0}]
    have_kernel = compiled_kernel() is not None
    rows = []
    for compiled in ((False, True) if have_kernel else (False,)):
        tag = ", compiled" if compiled else ", Python"
        rows += [
            single("paper (no lag, no dist.)" + tag, Plant(compiled=compiled), args.substeps,
                   args.repeats),
            single("motor lag" + tag, Plant(lag, compiled=compiled), args.substeps,
                   args.repeats)]
    rows.append(single("lag + input noise + gusts (Python)", Plant(lag, H, disturbances, wind),
                       args.substeps, args.repeats))
    print("\nsingle vehicle, cost of one 1 ms RK4 sub-step")
    print(f"{'configuration':36s} {'long call':>12s} {'RT factor':>10s} "
          f"{'1-step calls':>13s} {'RT factor':>10s}")
    for label, long_us, short_us in rows:
        print(f"{label:36s} {long_us:9.2f} us {1e3 / long_us:9.0f}x "
              f"{short_us:10.2f} us {1e3 / short_us:9.0f}x")

    if have_kernel:
        code = ("import time; t0 = time.perf_counter(); import numpy as np; "
                "from quad_sim.plant import Plant; p = Plant(compiled=True); "
                "p.step(np.zeros(12), np.zeros(4), 0.001); print(time.perf_counter() - t0)")
        load = min(float(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                        text=True, check=True).stdout) for _ in range(3))
        base = min(float(subprocess.run([sys.executable, "-c", code.replace(
            "compiled=True", "compiled=False")], capture_output=True, text=True,
            check=True).stdout) for _ in range(3))
        print(f"compiled sub-steps: loading them costs a fresh process {load - base:.2f} s "
              f"(numba import + cached kernels; best of 3); Plant(compiled=None) switches "
              f"after {COMPILE_AFTER} Python sub-steps")
    else:
        print("numba is not importable: the compiled sub-steps are not measured")

    print("\nbatch plant (paper configuration), 1 ms RK4")
    print(f"{'vehicles':>9s} {'vehicle-steps/s':>16s} {'us per sub-step':>16s}")
    for n in (1, 100, 10_000):
        rate = batch(n, args.repeats)
        print(f"{n:9d} {rate:16.3e} {n / rate * 1e6:16.1f}")


if __name__ == "__main__":
    main()
