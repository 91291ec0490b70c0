"""Speed of quad_mpc.bag and quad_mpc.analysis (printed, not asserted).

    python bench/bench_bag.py [--seconds 60] [--rate 100]

Writes a synthetic run (``--seconds`` of /quad/state, /quad/control, /quad/mpc/status at
``--rate`` Hz, one /quad/reference) with each compression, then times: writing, opening
(BagReader scans and checks every record), iterating the raw messages, decoding them, and
``analysis.compute``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc import analysis  # noqa: E402
from quad_mpc.bag import BagReader, BagWriter  # noqa: E402
from quad_mpc.cdr import message_encoder  # noqa: E402

NS = 1_000_000_000
PATHS = [str(ROOT), sys.prefix]


def stamp(ns: int) -> dict:
    return {"sec": ns // NS, "nanosec": ns % NS}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=100.0)
    args = parser.parse_args()
    steps = int(args.seconds * args.rate)
    period_ns = int(round(NS / args.rate))
    enc = {key: message_encoder(type_name, PATHS)
           for key, (_topic, type_name) in analysis.TOPICS.items()}
    # Pre-serialize so the figures are the bag's, not the pure-Python CDR encoder's.
    t = np.arange(steps) * period_ns
    grid = np.arange(int(args.seconds * 10) + 1) * 0.1
    reference = enc["reference"]({
        "start_time": stamp(0), "revision": 1, "t0": 0.0, "dt": 0.1, "x": np.cos(grid),
        "y": np.sin(grid), "z": -4.0 + 0 * grid, "yaw": 0 * grid})
    state = [enc["state"]({"header": {"stamp": stamp(int(ns))},
                           "position": {"x": np.cos(ns * 1e-9), "y": np.sin(ns * 1e-9),
                                        "z": -4.0},
                           "rotor_speeds": [420.0] * 4}) for ns in t]
    control = [enc["control"]({"header": {"stamp": stamp(int(ns))}, "u1": 6.4}) for ns in t]
    status = [enc["status"]({"header": {"stamp": stamp(int(ns))}, "solver_status": "solved",
                             "solve_time": 1e-3, "disturbance_estimate": [0.0] * 3})
              for ns in t]
    n_messages = 3 * steps + 1
    print(f"run: {args.seconds:g} s at {args.rate:g} Hz -> {n_messages} messages "
          f"({sum(map(len, state)) + sum(map(len, control)) + sum(map(len, status))} bytes "
          "of CDR)")
    work = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        for compression in ("zstd", "lz4", "none"):
            directory = work / compression
            start = time.perf_counter()
            with BagWriter(directory, compression=compression, search_paths=PATHS) as writer:
                for topic, type_name in analysis.TOPICS.values():
                    writer.add_topic(topic, type_name)
                writer.write("/quad/reference", reference, 1)
                for k in range(steps):
                    log = int(t[k]) + 10
                    writer.write("/quad/state", state[k], log)
                    writer.write("/quad/control", control[k], log + 1)
                    writer.write("/quad/mpc/status", status[k], log + 2)
            t_write = time.perf_counter() - start
            size = sum(p.stat().st_size for p in directory.iterdir())
            start = time.perf_counter()
            reader = BagReader(directory)
            t_open = time.perf_counter() - start
            start = time.perf_counter()
            messages = list(reader.messages())
            t_iter = time.perf_counter() - start
            start = time.perf_counter()
            for message in messages:
                _ = message.decoded
            t_decode = time.perf_counter() - start
            start = time.perf_counter()
            analysis.compute(directory)
            t_analysis = time.perf_counter() - start
            print(f"{compression:>5}: file {size / 1e6:.2f} MB | write {t_write:.3f} s "
                  f"({n_messages / t_write / 1e3:.0f} k msg/s) | open+check {t_open:.3f} s | "
                  f"iterate {t_iter:.3f} s ({n_messages / t_iter / 1e3:.0f} k msg/s) | "
                  f"decode {t_decode:.3f} s ({t_decode / n_messages * 1e6:.1f} us/msg) | "
                  f"analysis.compute {t_analysis:.3f} s")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
