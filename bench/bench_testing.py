"""Start-up of a test's graph with the pytest plugin quad_mpc.testing (printed, not asserted).

    scripts/run.sh python bench/bench_testing.py [--repeat 5] [--suite N] [--xdist] [--hogs 2]

* Graph start: wall time from a graph's creation (what the ``ros_graph`` fixture does on
  entry: reserve a domain, make a :class:`~quad_mpc.testing.RosGraph`) to the first
  measurement answered by an ``mpc_node`` started in it (``start`` waits for its publishers,
  the measurement publisher waits for the match, then one measurement and its command).
  "cold": the first graph of a new Python process (the modules imported before the clock
  starts, as pytest's collection does); "warm": the next graphs of that process. Each graph
  starts a fresh ``mpc_node`` process. Median and range of ``--repeat`` processes.
* ``--suite N``: the plugin's own tests (``test/core/testing``,
  ``test/multiprocess/test_testing_plugin.py``) run N times in a row (pytest-repeat), and with
  ``--xdist`` once more with ``pytest -n 2`` (pytest-xdist): passed / failed counts, wall time.
* ``--hogs K``: K CPU-bound busy loops beside everything above.

The machine's load average (1 min) is printed before and after.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: One process: a cold graph, then warm ones; prints the seconds of each as JSON.
_PROBE = r"""
import json, sys, tempfile, time
from pathlib import Path
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.qos import DATA
from quad_mpc.testing import RosGraph, reserve_domain
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement
import rclpy  # noqa: F401 - imported before the clock, as in a pytest session

def first_answer(root):
    t0 = time.monotonic()
    with reserve_domain() as domain, RosGraph(root, domain.domain_id) as graph:
        graph.start("mpc_node", params={"mode": "lockstep", "publish_predicted_path": False})
        probe = graph.probe(TOPICS["control"], ControlInput, DATA)
        probe.wait_for_publishers(1)
        pub = graph.publisher(TOPICS["measurement"], Measurement, DATA)
        msg = Measurement()
        msg.header.stamp = cv.ns_to_time(0)
        msg.header.frame_id = cv.WORLD_NED
        msg.indices = bytes([0, 1, 2, 6, 7, 8])
        msg.values = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
        pub.publish(msg)
        probe.wait(1, timeout=60.0)
        return time.monotonic() - t0

root = Path(tempfile.mkdtemp(prefix="bench_testing_"))
print(json.dumps([first_answer(root / str(k)) for k in range(int(sys.argv[1]))]))
"""


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f} (1 min) on {os.cpu_count()} cores"


def graph_starts(repeat: int, warm: int) -> tuple[list[float], list[float]]:
    cold, hot = [], []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", _PROBE, str(1 + warm)], check=True,
                             capture_output=True, text=True, timeout=600).stdout
        times = json.loads(out.strip().splitlines()[-1])
        cold.append(times[0])
        hot.extend(times[1:])
    return cold, hot


def summary(xs: list[float]) -> str:
    return (f"median {statistics.median(xs):.2f} s, range {min(xs):.2f}-{max(xs):.2f} s "
            f"({len(xs)} graphs)")


def suite(args: list[str]) -> str:
    tests = ["test/core/testing", "test/multiprocess/test_testing_plugin.py"]
    started = time.monotonic()
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          *args, *tests], cwd=REPO, capture_output=True, text=True)
    tail = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else run.stderr[-300:]
    return f"{tail} (exit {run.returncode}, {time.monotonic() - started:.0f} s wall)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="processes (cold graphs)")
    parser.add_argument("--warm", type=int, default=2, help="warm graphs per process")
    parser.add_argument("--suite", type=int, default=0, metavar="N",
                        help="run the plugin's own tests N times in a row")
    parser.add_argument("--xdist", action="store_true", help="and once with pytest -n 2")
    parser.add_argument("--hogs", type=int, default=0, help="CPU-bound loops beside")
    args = parser.parse_args(argv)
    from quad_mpc.ros.dds import configure_dds

    configure_dds()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.hogs)]
    try:
        print(f"before: {load()}; {args.hogs} CPU hog(s) beside", flush=True)
        cold, warm = graph_starts(args.repeat, args.warm)
        print(f"graph start to first measurement answered, cold: {summary(cold)}")
        if warm:
            print(f"graph start to first measurement answered, warm: {summary(warm)}")
        if args.suite:
            print(f"plugin tests x{args.suite} in a row: "
                  f"{suite(['--count', str(args.suite)])}", flush=True)
        if args.xdist:
            if importlib.util.find_spec("xdist") is None:
                print("pytest -n 2: pytest-xdist not installed "
                      "(.venv/bin/pip install pytest-xdist -c constraints.txt)")
            else:
                print(f"plugin tests with pytest -n 2: {suite(['-n', '2'])}")
        print(f"after: {load()}")
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        for p in hogs:
            p.kill()
            p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
