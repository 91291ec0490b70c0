"""The floor of a lockstep step on this machine: rclpy + Fast DDS doing nothing else (printed).

    scripts/run.sh python bench/bench_dds_floor.py [--round-trips 5000] [--repeat 3]

A lockstep step is at least one round trip between two node processes: the simulator publishes
a measurement, the controller takes it and publishes a command, the simulator takes that.
This script times that round trip with nothing else in it: an 8-byte payload (std_msgs/UInt64
raw bytes), no computation, the nodes' executor (``quad_mpc.ros.node.make_executor``) and QoS
(``qos.PAIRED_INPUT``), over the project's loopback-only DDS profile on a private
ROS_DOMAIN_ID. Measured:

* with the two processes alone, and with a third that subscribes to both topics, as the
  recorder does in every run;
* the wall time per round trip (median of ``--repeat`` series of ``--round-trips``), and the
  CPU time per round trip of the process that starts each one;
* the cost of one ``Publisher.publish`` of raw bytes in this process with no reader, for
  comparison: the rest of a publish's cost is the delivery to each matched reader.

The highest real-time factor a 50 Hz lockstep loop could reach if each step were only that
round trip is ``0.02 s / round trip``; a run's step carries about 8 messages, several with 2
readers (``bench/bench_lockstep.py`` prints them), plus the plant and the controller.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PING, PONG = "/floor/ping", "/floor/pong"
#: An encapsulated little-endian CDR UInt64 (header + 8 bytes).
PAYLOAD = b"\x00\x01\x00\x00" + bytes(8)


def _node(name: str):
    import rclpy

    from quad_mpc.ros.dds import configure_dds

    configure_dds()   # the loopback-only profile in every process of this script
    rclpy.init()
    return rclpy.create_node(name)


def _serve(role: str, seconds: float) -> None:
    """``echo``: publish every ping back as a pong; ``sink``: take both, as a recorder."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import UInt64

    from quad_mpc.ros.node import make_executor
    from quad_mpc.ros.qos import PAIRED_INPUT

    node = _node(f"floor_{role}")
    if role == "echo":
        pub = node.create_publisher(UInt64, PONG, PAIRED_INPUT)
        node.create_subscription(UInt64, PING, pub.publish, PAIRED_INPUT, raw=True)
    else:
        for topic in (PING, PONG):
            node.create_subscription(UInt64, topic, lambda data: None, PAIRED_INPUT, raw=True)
    executor = make_executor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    try:
        while rclpy.ok() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except ExternalShutdownException:   # the SIGTERM of the end of a series
        pass


def _ping(n: int, repeat: int, readers: int) -> tuple[list[float], list[float]]:
    """``repeat`` series of ``n`` round trips: (wall per round trip [s], CPU per round trip
    [s]) of each series."""
    from std_msgs.msg import UInt64

    from quad_mpc.ros.node import make_executor
    from quad_mpc.ros.qos import PAIRED_INPUT

    node = _node("floor_ping")
    pub = node.create_publisher(UInt64, PING, PAIRED_INPUT)
    state = {"left": 0}

    def on_pong(_data: bytes) -> None:
        state["left"] -= 1
        if state["left"] > 0:
            pub.publish(PAYLOAD)

    node.create_subscription(UInt64, PONG, on_pong, PAIRED_INPUT, raw=True)
    executor = make_executor()
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < readers or node.count_publishers(PONG) < 1:
        if time.monotonic() > deadline:
            raise SystemExit("bench_dds_floor: the other processes were not discovered "
                             "within 30 s")
        executor.spin_once(timeout_sec=0.05)
    walls, cpus = [], []
    for _ in range(repeat + 1):          # the first series warms up (not counted)
        state["left"] = n
        wall, cpu = time.perf_counter(), time.process_time()
        pub.publish(PAYLOAD)
        while state["left"] > 0:
            executor.spin_once(timeout_sec=0.05)
        walls.append((time.perf_counter() - wall) / n)
        cpus.append((time.process_time() - cpu) / n)
    return walls[1:], cpus[1:]


def _publish_alone(n: int) -> float:
    """Seconds per ``publish`` of raw bytes with no reader (this process)."""
    from std_msgs.msg import UInt64

    from quad_mpc.ros.qos import PAIRED_INPUT

    node = _node("floor_alone")
    pub = node.create_publisher(UInt64, "/floor/alone", PAIRED_INPUT)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(n):
            pub.publish(PAYLOAD)
        best = min(best, (time.perf_counter() - start) / n)
    return best


def _run_series(args, with_sink: bool) -> tuple[float, float]:
    me = [sys.executable, __file__]
    helpers = ["echo", "sink"] if with_sink else ["echo"]
    seconds = str(60.0 + args.round_trips * args.repeat * 0.005)
    procs = [subprocess.Popen(me + ["--role", role, "--seconds", seconds])
             for role in helpers]
    try:
        out = subprocess.run(me + ["--role", "ping", "--round-trips", str(args.round_trips),
                                   "--repeat", str(args.repeat),
                                   "--readers", str(len(helpers))],
                             capture_output=True, text=True, check=True).stdout
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(10)
    wall, cpu = (float(v) for v in out.split())
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=5000,
                        help="round trips per series (default 5000)")
    parser.add_argument("--repeat", type=int, default=3, help="series (default 3; median)")
    parser.add_argument("--role", choices=("ping", "echo", "sink"), help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=60.0, help=argparse.SUPPRESS)
    parser.add_argument("--readers", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role in ("echo", "sink"):
        _serve(args.role, args.seconds)
        return
    if args.role == "ping":
        walls, cpus = _ping(args.round_trips, args.repeat, args.readers)
        print(statistics.median(walls), statistics.median(cpus))
        return

    from quad_mpc.ros.dds import configure_dds

    configure_dds()   # loopback-only profile, inherited by every process started here
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(101, 200))
    print(f"DDS floor, {datetime.now():%Y-%m-%d %H:%M}, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs", flush=True)
    for with_sink in (False, True):
        wall, cpu = _run_series(args, with_sink)
        what = "with a recorder-like third reader" if with_sink else "two processes alone"
        print(f"  round trip, {what}: {wall * 1e6:.0f} us wall, {cpu * 1e6:.0f} us of the "
              f"pinging process's CPU; a 50 Hz lockstep loop of nothing but this round trip: "
              f"{0.02 / wall:.0f}x real time", flush=True)
    alone = subprocess.run([sys.executable, "-c",
                            "import sys; sys.path.insert(0, sys.argv[1]); "
                            "from bench.bench_dds_floor import _publish_alone; "
                            "print(_publish_alone(20000))", str(ROOT)],
                           capture_output=True, text=True, check=True).stdout
    print(f"  one publish of raw bytes with no reader: {float(alone) * 1e6:.1f} us wall")
    print(f"  load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
