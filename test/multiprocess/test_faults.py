"""Fault-injection campaigns against running nodes and the ``analyze`` CLI (issue 8).

Each campaign is a function returning its figures (a dict); the tests run a CI-size share and
assert the contract, ``bench/reliability.py --full`` runs the full counts and prints them.

2. Malformed messages: a lockstep ``mpc_node`` (its own process) gets malformed
   ``/quad/measurement`` and ``/quad/reference`` messages interleaved with valid ones. It must
   stay alive, answer every measurement (malformed ones with the safe command,
   MODE_INVALID_INPUT), publish only finite commands inside the input bounds, and count every
   rejection in ``MpcStatus.rejected_inputs_total``.
3. Dropouts: a realtime ``mpc_node`` fed at 50 Hz. Measurements stop for 0.5 s ->
   MODE_STALE_STATE with hover thrust within state_timeout + one control period of the last
   measurement, normal mode again with fresh data; a reference whose samples end ->
   MODE_STALE_REFERENCE once end + reference_timeout has passed.
4. Recording integrity: sim_node + mpc_node + recorder_node stopped by SIGINT at random times
   (complete bag, every grid topic a gap-free prefix from t = 0, consistent counts), and the
   recorder killed by SIGKILL (bag readable, only the last unflushed chunk lost); SIGINT to an
   mpc_node busy answering measurements (exit 0 with the final safe command within 2.5 s).
5. Corrupted bags: truncated / bit-flipped / absurd-length copies of ``bags/sample`` through the
   ``analyze`` executable: exit 0 (partial, with a warning) or 2 (one-line error), never a
   traceback, never a hang (10 s cap each).

(Campaign 1, property-based tests of the core, is test/core/test_properties.py.)

Timing bounds: the dropout detection latency is checked against its specification (state_timeout
+ Ts after the last measurement; Ts after the reference's end + reference_timeout) plus
:data:`JITTER` of scheduling allowance for a loaded 2-core CI machine; the bench prints the
measured distribution.
"""

from __future__ import annotations

import concurrent.futures
import json
import math
import random
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from quad_mpc.ros import conversions as cv
from quad_mpc.bag import BagReader, recover
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, ReferenceTrajectory
from quad_sim.params import VehicleParams
from mcap_utils import top_records
from ros_utils import Proc, executable, ros_context, spin_until

pytestmark = pytest.mark.multiprocess

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "sample"
#: CI shares of the campaigns (bench/reliability.py --full: 1000 / 100 / 100 + 20 / 50 / 1000).
CI = {"malformed": 100, "dropouts": 5, "clean_stops": 3, "kills": 2, "sigint": 4,
      "corrupt_bags": 100}

VEHICLE = VehicleParams()
LOWER, UPPER = VEHICLE.input_bounds()
HOVER = np.array([VEHICLE.hover_thrust, 0.0, 0.0, 0.0])
MEASURED = [0, 1, 2, 6, 7, 8]
HOVER_Y = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
TS = 0.02                      # mpc_node's default control period [s]
MS = 1_000_000                 # ns per ms
NORMAL = {MpcStatus.MODE_MPC, MpcStatus.MODE_SHIFTED_PLAN, MpcStatus.MODE_FALLBACK_LQR}
#: Scheduling allowance [s] on top of a specified detection latency (CI machines are loaded).
JITTER = 0.1


def stop_and_report(proc: Proc, fig: dict) -> None:
    """SIGINT ``proc``; its exit code, a traceback flag and its log tail go into ``fig``; its
    log files are removed."""
    fig["exit_code"] = proc.stop(signal.SIGINT)
    out, err = proc.output()
    fig["traceback"] = "Traceback" in out + err
    fig["log_tail"] = (out + err)[-2000:]
    shutil.rmtree(proc.dir, ignore_errors=True)


def check_command(msg: ControlInput, figures: dict) -> np.ndarray:
    """Count a received command; non-finite or out-of-bounds ones are counted separately."""
    u = np.array([msg.u1, msg.u2, msg.u3, msg.u4])
    figures["commands"] += 1
    if not np.all(np.isfinite(u)):
        figures["non_finite"] += 1
    elif np.any(u < LOWER) or np.any(u > UPPER):
        figures["out_of_bounds"] += 1
    return u


class Client:
    """The test's own node: publishes measurements/references, records controls/statuses."""

    def __init__(self, ctx, name: str = "fault_injector") -> None:
        self.node = Node(name, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.pub_meas = self.node.create_publisher(Measurement, TOPICS["measurement"], DATA)
        self.pub_ref = self.node.create_publisher(ReferenceTrajectory, TOPICS["reference"],
                                                  LATCHED)
        self.controls: list[tuple[int, ControlInput]] = []     # (received [ns], message)
        self.statuses: list[tuple[int, MpcStatus]] = []
        self.node.create_subscription(ControlInput, TOPICS["control"],
                                      lambda m: self.controls.append((time.time_ns(), m)), DATA)
        self.node.create_subscription(MpcStatus, TOPICS["status"],
                                      lambda m: self.statuses.append((time.time_ns(), m)), DATA)

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout, step=0.002)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_for_mpc_node(self, timeout: float = 30.0) -> bool:
        return self.spin_until(
            lambda: (self.pub_meas.get_subscription_count() >= 1
                     and self.pub_ref.get_subscription_count() >= 1
                     and self.node.count_publishers(TOPICS["control"]) >= 1
                     and self.node.count_publishers(TOPICS["status"]) >= 1), timeout)

    def measurement(self, stamp_ns: int, indices=MEASURED, values=HOVER_Y) -> None:
        msg = Measurement()
        msg.header.stamp = cv.ns_to_time(stamp_ns)
        msg.header.frame_id = cv.WORLD_NED
        msg.indices = bytes(indices)
        msg.values = [float(v) for v in values]
        self.pub_meas.publish(msg)

    def start_feed(self, period: float = TS) -> dict:
        """Publish a hover measurement stamped with the wall time every ``period`` s while
        ``feed["on"]``; ``feed["last"]`` is the stamp [ns] of the last one sent."""
        feed = {"on": True, "last": 0}

        def tick() -> None:
            if feed["on"]:
                feed["last"] = time.time_ns()
                self.measurement(feed["last"])

        self.node.create_timer(period, tick)
        return feed

    def start_normal_control(self, proc: Proc) -> None:
        """Realtime: once the mpc_node is matched, send a 4000 s reference and wait until the
        node controls normally from the fed measurements."""
        assert self.wait_for_mpc_node(), proc.output()
        self.pub_ref.publish(reference(time.time_ns(), n=400, dt=10.0))
        assert self.spin_until(lambda: self.statuses and self.statuses[-1][1].mode in NORMAL,
                               20.0), proc.output()

    def handshake(self, stamp_ns: int, timeout: float = 30.0) -> int:
        """Lockstep: send measurements until one is answered (both directions matched; the
        answers to earlier tries may be lost while matching). Returns the next free stamp."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.measurement(stamp_ns)
            stamp_ns += 20 * MS
            if self.spin_until(lambda: self.controls and self.statuses, 0.5):
                break
        self.spin_for(0.3)          # stragglers
        return stamp_ns

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def reference(start_ns: int, n: int = 50, dt: float = 0.1, z: float = -1.0,
              **fields) -> ReferenceTrajectory:
    """A hover reference at (0, 0, z) with ``n`` samples; ``fields`` override message fields."""
    msg = ReferenceTrajectory()
    msg.header.stamp = cv.ns_to_time(start_ns)
    msg.header.frame_id = cv.WORLD_NED
    msg.start_time = cv.ns_to_time(start_ns)
    msg.name = "fault_test"
    msg.t0, msg.dt = 0.0, dt
    msg.x, msg.y, msg.z, msg.yaw = [0.0] * n, [0.0] * n, [z] * n, [0.0] * n
    for key, value in fields.items():
        setattr(msg, key, value)
    return msg


# ============================================================================ 2. malformed
MEASUREMENT_FAULTS = ("index order", "index subset", "index superset", "index out of range",
                      "duplicate index", "length mismatch", "nan", "inf", "huge", "empty",
                      "empty indices")
REFERENCE_FAULTS = ("length y", "length yaw", "velocity length", "partial velocity", "dt zero",
                    "dt negative", "dt nan", "dt inf", "t0 nan", "t0 inf", "nan sample",
                    "inf sample", "huge sample", "empty")


def malformed_measurement(rng: random.Random, kind: str) -> tuple[list[int], list[float]]:
    idx, vals = list(MEASURED), list(HOVER_Y)
    if kind == "index order":
        while idx == MEASURED:
            rng.shuffle(idx)
    elif kind == "index subset":
        idx = sorted(rng.sample(MEASURED, rng.randint(1, 5)))
        vals = vals[:len(idx)]
    elif kind == "index superset":
        idx = idx + [rng.choice([3, 4, 5, 9, 10, 11])]
        vals = vals + [0.0]
    elif kind == "index out of range":
        idx[rng.randrange(6)] = rng.randint(12, 255)
    elif kind == "duplicate index":
        i, j = rng.sample(range(6), 2)
        idx[i] = idx[j]
    elif kind == "length mismatch":
        vals = [0.0] * rng.choice([0, 1, 2, 3, 4, 5, 7, 8, 12, 100])
    elif kind in ("nan", "inf", "huge"):
        bad = {"nan": [math.nan], "inf": [math.inf, -math.inf],
               "huge": [1e300, -1e300, 1.7e308, 1.0000001e6, -5e7]}[kind]
        for _ in range(rng.randint(1, 3)):
            vals[rng.randrange(6)] = rng.choice(bad)
    elif kind == "empty":
        idx, vals = [], []
    elif kind == "empty indices":
        idx = []
    return idx, vals


def malformed_reference(rng: random.Random, kind: str) -> ReferenceTrajectory:
    n = rng.randint(2, 60)
    msg = reference(0, n=n)
    if kind == "length y":
        msg.y = [0.0] * rng.choice([0, n - 1, n + 1])
    elif kind == "length yaw":
        msg.yaw = [0.0] * rng.choice([0, n - 1, n + 3])
    elif kind == "velocity length":
        msg.vx = msg.vy = msg.vz = [0.0] * rng.choice([1, n - 1, n + 1])
    elif kind == "partial velocity":
        msg.vx = [0.0] * n
    elif kind == "dt zero":
        msg.dt = rng.choice([0.0, -0.0])
    elif kind == "dt negative":
        msg.dt = rng.choice([-0.01, -1.0, -1e300, -math.inf])
    elif kind == "dt nan":
        msg.dt = math.nan
    elif kind == "dt inf":
        msg.dt = math.inf
    elif kind == "t0 nan":
        msg.t0 = math.nan
    elif kind == "t0 inf":
        msg.t0 = rng.choice([math.inf, -math.inf])
    elif kind in ("nan sample", "inf sample", "huge sample"):
        value = {"nan sample": math.nan, "inf sample": rng.choice([math.inf, -math.inf]),
                 "huge sample": rng.choice([1e300, -1e300, 2e6])}[kind]
        field = rng.choice(["x", "y", "z", "yaw", "vx"])
        if field == "vx":
            msg.vx = msg.vy = msg.vz = [0.0] * n
        arr = list(getattr(msg, field))
        arr[rng.randrange(n)] = value
        setattr(msg, field, arr)
    elif kind == "empty":
        msg.x = msg.y = msg.z = msg.yaw = []
    return msg


def malformed_campaign(n_per_topic: int, seed: int = 8) -> dict:
    """Malformed and valid messages, interleaved, to a lockstep mpc_node (own process)."""
    rng = random.Random(seed)
    events = ([("bad measurement", rng.choice(MEASUREMENT_FAULTS)) for _ in range(n_per_topic)]
              + [("bad reference", rng.choice(REFERENCE_FAULTS)) for _ in range(n_per_topic)]
              + [("measurement", "valid")] * n_per_topic
              + [("measurement", "extreme")] * max(1, n_per_topic // 10)
              + [("reference", "valid")] * max(1, n_per_topic // 10))
    rng.shuffle(events)
    fig = {"bad measurements": 0, "bad references": 0, "valid measurements": 0,
           "valid references": 0, "commands": 0, "non_finite": 0, "out_of_bounds": 0,
           "unanswered": 0, "wrong mode": 0, "uncounted rejections": 0, "rejected_total": 0,
           "expected_rejections": 0, "alive": False, "exit_code": None, "traceback": False,
           "kinds": {}}
    with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep"]) as proc, \
            ros_context() as ctx:
        client = Client(ctx)
        try:
            assert client.wait_for_mpc_node(), proc.output()
            stamp = [0]
            expected = [0]

            def exchange(indices=MEASURED, values=HOVER_Y) -> MpcStatus | None:
                """One measurement -> its command and status (lockstep: exactly one each)."""
                s = stamp[0]
                stamp[0] += 20 * MS
                n_c, n_s = len(client.controls), len(client.statuses)
                client.measurement(s, indices, values)
                ok = client.spin_until(lambda: len(client.controls) > n_c
                                       and len(client.statuses) > n_s, 10.0)
                if not ok:
                    fig["unanswered"] += 1
                    return None
                for _, msg in client.controls[n_c:]:
                    check_command(msg, fig)
                assert len(client.controls) == n_c + 1 and len(client.statuses) == n_s + 1
                status = client.statuses[-1][1]
                assert cv.time_to_ns(status.header.stamp) == s
                assert cv.time_to_ns(client.controls[-1][1].header.stamp) == s
                fig["rejected_total"] = status.rejected_inputs_total
                return status

            stamp[0] = client.handshake(stamp[0])
            assert client.controls, proc.output()
            for _, msg in client.controls:
                check_command(msg, fig)
            for what, kind in events:
                fig["kinds"][kind] = fig["kinds"].get(kind, 0) + 1
                if what == "bad measurement":
                    fig["bad measurements"] += 1
                    expected[0] += 1
                    status = exchange(*malformed_measurement(rng, kind))
                    if status is not None:
                        u = np.array([client.controls[-1][1].u1, client.controls[-1][1].u2,
                                      client.controls[-1][1].u3, client.controls[-1][1].u4])
                        if (status.mode != MpcStatus.MODE_INVALID_INPUT
                                or not np.array_equal(u, HOVER)):
                            fig["wrong mode"] += 1
                        if status.rejected_inputs_total != expected[0]:
                            fig["uncounted rejections"] += 1
                elif what == "measurement":
                    fig["valid measurements"] += 1
                    values = HOVER_Y
                    if kind == "extreme":   # valid (|v| < 1e6), far from anything reasonable
                        values = [rng.uniform(-9e5, 9e5) for _ in range(3)] + [
                            rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5),
                            rng.uniform(-3.1, 3.1)]
                    status = exchange(MEASURED, values)
                    if status is not None and status.mode == MpcStatus.MODE_INVALID_INPUT:
                        fig["wrong mode"] += 1
                elif what == "bad reference":
                    fig["bad references"] += 1
                    expected[0] += 1
                    client.pub_ref.publish(malformed_reference(rng, kind))
                    # latched, depth 1: wait until it is counted before sending anything else
                    for _ in range(200):
                        status = exchange()
                        if status is not None and status.rejected_inputs_total >= expected[0]:
                            break
                    else:
                        fig["uncounted rejections"] += 1
                else:
                    fig["valid references"] += 1
                    client.pub_ref.publish(reference(0, n=rng.randint(1, 200),
                                                     z=rng.uniform(-5.0, 0.0)))
                    client.pub_ref.wait_for_all_acked(Duration(seconds=2.0))
                    exchange()
            fig["expected_rejections"] = expected[0]
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    return fig


def check_malformed(fig: dict) -> None:
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    assert fig["unanswered"] == 0
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0, fig
    assert fig["wrong mode"] == 0, fig
    assert fig["uncounted rejections"] == 0
    assert fig["rejected_total"] == fig["expected_rejections"] == (
        fig["bad measurements"] + fig["bad references"]), fig


def test_malformed_messages_to_a_running_mpc_node():
    fig = malformed_campaign(CI["malformed"])
    print({k: v for k, v in fig.items() if k not in ("log_tail", "kinds")})
    check_malformed(fig)
    assert set(MEASUREMENT_FAULTS) <= set(fig["kinds"]) or CI["malformed"] < 30
    assert set(REFERENCE_FAULTS) <= set(fig["kinds"]) or CI["malformed"] < 30


# ============================================================================ 3. dropouts
def dropout_campaign(n_cycles: int, state_timeout: float = 0.2,
                     reference_timeout: float = 0.5, gap: float = 0.5) -> dict:
    """A realtime mpc_node; measurement dropouts of ``gap`` s, then references that end."""
    fig = {"state cycles": 0, "state detected": 0, "state latency": [],
           "state latency received": [], "state early": 0, "wrong command or mode": 0,
           "state resumed": 0, "state resume latency": [],
           "reference cycles": 0, "reference detected": 0, "reference latency": [],
           "reference early": 0, "reference resumed": 0, "reference resume latency": [],
           "commands": 0, "non_finite": 0, "out_of_bounds": 0, "alive": False,
           "exit_code": None, "traceback": False}
    # Fed with wall-clock stamps and no simulator: the controller runs on wall time.
    args = ["--ros-args", "-p", "mode:=realtime", "-p", "use_sim_time:=false",
            "-p", f"state_timeout:={state_timeout}",
            "-p", f"reference_timeout:={reference_timeout}"]
    with Proc("mpc_node", args) as proc, ros_context() as ctx:
        client = Client(ctx, "dropout_injector")
        feed = client.start_feed()
        try:
            client.start_normal_control(proc)

            def statuses_since(k: int):
                return client.statuses[k:]

            for _ in range(n_cycles):
                # ---- measurement dropout
                fig["state cycles"] += 1
                feed["on"] = True
                client.spin_for(0.3)
                feed["on"] = False
                last = feed["last"]
                k0, c0 = len(client.statuses), len(client.controls)
                found = client.spin_until(lambda: any(
                    s.mode == MpcStatus.MODE_STALE_STATE for _, s in statuses_since(k0)), 3.0)
                if found:
                    fig["state detected"] += 1
                    recv, status = next((r, s) for r, s in statuses_since(k0)
                                        if s.mode == MpcStatus.MODE_STALE_STATE)
                    latency = (cv.time_to_ns(status.header.stamp) - last) * 1e-9
                    fig["state latency"].append(latency)
                    fig["state latency received"].append((recv - last) * 1e-9)
                    if latency < state_timeout - 0.002:
                        fig["state early"] += 1
                client.spin_until(lambda: False, max(0.0, gap - (time.time_ns() - last) * 1e-9))
                # during the gap: normal control from the last measurement, then stale state
                # with hover thrust and level attitude (nothing else)
                for _, status in statuses_since(k0):
                    if status.mode not in NORMAL | {MpcStatus.MODE_STALE_STATE}:
                        fig["wrong command or mode"] += 1
                for _, msg in client.controls[c0:]:
                    u = check_command(msg, fig)
                    if cv.time_to_ns(msg.header.stamp) - last > (state_timeout + TS) * 1e9 \
                            and not np.array_equal(u, HOVER):
                        fig["wrong command or mode"] += 1
                resume = time.time_ns()
                feed["on"] = True
                k1 = len(client.statuses)
                if client.spin_until(lambda: any(s.mode in NORMAL and cv.time_to_ns(
                        s.header.stamp) >= resume for _, s in statuses_since(k1)), 3.0):
                    fig["state resumed"] += 1
                    recv = next(r for r, s in statuses_since(k1) if s.mode in NORMAL
                                and cv.time_to_ns(s.header.stamp) >= resume)
                    fig["state resume latency"].append((recv - resume) * 1e-9)

                # ---- reference ends
                fig["reference cycles"] += 1
                start = time.time_ns()
                short = reference(start, n=4, dt=0.1)           # last sample at start + 0.3 s
                deadline = start + int((0.3 + reference_timeout) * 1e9)
                k0, c0 = len(client.statuses), len(client.controls)
                client.pub_ref.publish(short)
                found = client.spin_until(lambda: any(
                    s.mode == MpcStatus.MODE_STALE_REFERENCE for _, s in statuses_since(k0)),
                    0.3 + reference_timeout + 3.0)
                if found:
                    fig["reference detected"] += 1
                    recv = next(r for r, s in statuses_since(k0)
                                if s.mode == MpcStatus.MODE_STALE_REFERENCE)
                    fig["reference latency"].append((recv - deadline) * 1e-9)
                    if recv < deadline:
                        fig["reference early"] += 1
                client.spin_for(0.1)
                for _, msg in client.controls[c0:]:
                    check_command(msg, fig)
                renewed = time.time_ns()
                k1 = len(client.statuses)
                client.pub_ref.publish(reference(renewed, n=400, dt=10.0))
                if client.spin_until(lambda: any(
                        s.mode in NORMAL and cv.time_to_ns(s.header.stamp) >= renewed
                        for _, s in statuses_since(k1)), 3.0):
                    fig["reference resumed"] += 1
                    recv = next(r for r, s in statuses_since(k1) if s.mode in NORMAL
                                and cv.time_to_ns(s.header.stamp) >= renewed)
                    fig["reference resume latency"].append((recv - renewed) * 1e-9)
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    return fig


def check_dropouts(fig: dict, state_timeout: float = 0.2, reference_timeout: float = 0.5
                   ) -> None:
    assert fig["alive"] and fig["exit_code"] == 0 and not fig["traceback"], fig["log_tail"]
    n = fig["state cycles"]
    assert fig["state detected"] == fig["state resumed"] == n, fig
    assert fig["reference detected"] == fig["reference resumed"] == fig["reference cycles"]
    assert fig["state early"] == 0 and fig["reference early"] == 0, fig
    assert fig["wrong command or mode"] == 0, fig
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0, fig
    assert max(fig["state latency"]) <= state_timeout + TS + JITTER, fig["state latency"]
    assert max(fig["reference latency"]) <= TS + JITTER, fig["reference latency"]


def test_measurement_and_reference_dropouts_in_realtime_mode():
    fig = dropout_campaign(CI["dropouts"])
    print({k: (np.round(v, 4).tolist() if isinstance(v, list) else v)
           for k, v in fig.items() if k != "log_tail"})
    check_dropouts(fig)


# ============================================================================ 4. recording
def _stamps(reader: BagReader, topic: str) -> list[int]:
    """header.stamp (or Clock.clock) of every message, read from the CDR bytes."""
    out = []
    for m in reader.messages(topic):
        fmt = "<iI" if m.data[1] == 1 else ">iI"
        sec, nsec = struct.unpack_from(fmt, m.data, 4)
        out.append(sec * 1_000_000_000 + nsec)
    return out


def _is_grid(stamps: list[int], period_ns: int) -> bool:
    return stamps == [k * period_ns for k in range(len(stamps))]


def _wait_for_text(proc: Proc, text: str, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.popen.poll() is not None:
            return False
        out, err = proc.output()
        if text in out + err:
            return True
        time.sleep(0.02)
    return False


def finish(proc: Proc) -> tuple[str, str]:
    """Stop ``proc`` if it still runs (SIGKILL), return its output, remove its log files."""
    if proc.popen.poll() is None:
        proc.stop(signal.SIGKILL)
    out, err = proc.output()
    proc.out.close()
    proc.err.close()
    shutil.rmtree(proc.dir, ignore_errors=True)
    return out, err


def recording_run(directory: Path, rng: random.Random, ending: str) -> dict:
    """One run of sim_node + mpc_node + recorder_node (lockstep), ended by ``ending``:
    "orchestrated" (SIGINT to mpc_node, recorder_node, then sim_node, as ``reproduce`` does),
    "simultaneous" (SIGINT to all three at once, like Ctrl-C on a launch) or "kill" (SIGKILL to
    the recorder, then SIGINT to the others)."""
    bag = directory / "bag"
    rec = Proc("recorder_node", ["--ros-args", "-p", f"output_dir:={bag}"])
    mpc = Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep",
                            "-p", "start_without_reference:=true"])
    sim = Proc("sim_node", ["--ros-args", "-p", "min_state_subscribers:=1",
                            "-p", "min_measurement_subscribers:=2", "-p", "start_delay:=0.5"])
    procs = {"recorder_node": rec, "mpc_node": mpc, "sim_node": sim}
    result = {"ending": ending, "codes": {}, "traceback": False, "started": False}
    try:
        result["started"] = _wait_for_text(sim, "starting the run", 60.0)
        time.sleep(rng.uniform(0.1, 2.5) if ending != "kill" else rng.uniform(0.3, 3.0))
        if ending == "orchestrated":
            result["codes"]["mpc_node"] = mpc.stop(signal.SIGINT)
            time.sleep(0.3)        # the lockstep sim now waits: nothing new is published
            result["codes"]["recorder_node"] = rec.stop(signal.SIGINT)
            result["codes"]["sim_node"] = sim.stop(signal.SIGINT)
        elif ending == "simultaneous":
            for p in procs.values():
                p.popen.send_signal(signal.SIGINT)
            for name, p in procs.items():
                try:
                    result["codes"][name] = p.popen.wait(10)
                except subprocess.TimeoutExpired:
                    result["codes"][name] = p.stop(signal.SIGKILL)
        else:
            result["kill_ns"] = time.time_ns()
            result["codes"]["recorder_node"] = rec.stop(signal.SIGKILL)
            result["codes"]["mpc_node"] = mpc.stop(signal.SIGINT)
            result["codes"]["sim_node"] = sim.stop(signal.SIGINT)
    finally:
        logs = []
        for name, p in procs.items():
            out, err = finish(p)
            logs.append(f"--- {name}\n{out}{err}")
            if "Traceback" in out + err:
                result["traceback"] = True
        result["logs"] = "\n".join(logs)[-4000:]
    result.update(check_bag(bag, ending))
    return result


def check_bag(bag: Path, ending: str) -> dict:
    """Integrity figures of a recorded bag (no assertion: the caller judges)."""
    out = {"readable": False, "complete": False, "problems": []}
    try:
        reader = BagReader(bag)
    except Exception as exc:  # noqa: BLE001 - any failure to open is the finding
        out["problems"].append(f"BagReader: {type(exc).__name__}: {exc}")
        return out
    out["readable"] = True
    out["complete"] = not reader.truncated and not reader.warnings and (
        bag / "metadata.yaml").is_file()
    problems = out["problems"]
    state = _stamps(reader, TOPICS["state"])
    clock = _stamps(reader, TOPICS["clock"])
    odom = _stamps(reader, TOPICS["odom"])
    meas = _stamps(reader, TOPICS["measurement"])
    controls = [m.decoded for m in reader.messages(TOPICS["control"])]
    status = _stamps(reader, TOPICS["status"])
    out["counts"] = {"state": len(state), "clock": len(clock), "odom": len(odom),
                     "measurement": len(meas), "control": len(controls),
                     "status": len(status)}
    out["sim_seconds"] = state[-1] * 1e-9 if state else 0.0
    for name, stamps, period in (("state", state, 10), ("clock", clock, 10),
                                 ("odom", odom, 10), ("measurement", meas, 20)):
        if not _is_grid(stamps, period * MS):
            problems.append(f"{name} stamps are not a gap-free {period} ms grid from 0")
    if not state:
        problems.append("no /quad/state recorded")
    answered = [cv.time_to_ns(c.header.stamp) for c in controls
                if c.header.frame_id != "safe_stop"]
    safe_stops = [c for c in controls if c.header.frame_id == "safe_stop"]
    if len(set(answered)) != len(answered) or not set(answered) <= set(meas):
        problems.append("a control answers no recorded measurement, or one twice")
    shorter, longer = sorted((status, answered), key=len)
    if longer[:len(shorter)] != shorter or len(longer) - len(shorter) > (
            0 if ending == "orchestrated" else 1):
        problems.append("status stamps differ from the answered control stamps")
    if ending == "orchestrated":
        # Nothing was in flight when the recorder stopped: everything the sim published is in.
        if not (len(state) == len(clock) == len(odom) == 2 * len(meas) - 1):
            problems.append(f"counts disagree: {out['counts']} (expected state = clock = "
                            f"odom = 2 measurement - 1)")
        if answered != meas[:len(answered)] or len(answered) + len(safe_stops) + 1 != len(meas):
            problems.append("every measurement but the last must be answered exactly once")
        if len(safe_stops) != 1:
            problems.append(f"{len(safe_stops)} safe_stop commands recorded (expected 1)")
    else:
        # Stopped while data was in flight: each topic is a prefix; tails may differ by a step.
        if state and max(len(state), len(clock), len(odom)) - min(len(state), len(clock),
                                                                 len(odom)) > 1:
            problems.append(f"state/clock/odom counts differ by more than one step: "
                            f"{out['counts']}")
        if state and abs(len(meas) - (len(state) + 1) // 2) > 1:
            problems.append(f"measurement count {len(meas)} does not match state count "
                            f"{len(state)}")
        if len(meas) - len(answered) > 2:
            problems.append(f"{len(meas) - len(answered)} recorded measurements unanswered")
    if ending == "kill":
        times = [m.log_time_ns for m in reader.messages()]
        out["last_log_ns"] = max(times) if times else None
        if state and len(state) > 1:
            log_state = [m.log_time_ns for m in reader.messages(TOPICS["state"])]
            wall = (log_state[-1] - log_state[0]) * 1e-9
            out["real_time_factor"] = state[-1] * 1e-9 / wall if wall > 0 else math.nan
    return out


def recording_campaign(n_clean: int, n_kill: int, seed: int = 4,
                       flush_period: float = 1.0) -> dict:
    rng = random.Random(seed)
    fig = {"clean runs": 0, "clean ok": 0, "kill runs": 0, "kill ok": 0, "not started": 0,
           "tracebacks": 0, "bad exit codes": 0, "incomplete": 0, "problems": [],
           "lost wall seconds": [], "lost sim seconds": [], "recovered": 0,
           "sim seconds": [], "endings": {}}
    work = Path(tempfile.mkdtemp(prefix="quad_recording_campaign_"))
    try:
        plan = ["orchestrated" if k % 2 == 0 else "simultaneous" for k in range(n_clean)]
        plan += ["kill"] * n_kill
        for k, ending in enumerate(plan):
            run_dir = work / f"run{k:03d}"
            run_dir.mkdir()
            r = recording_run(run_dir, rng, ending)
            fig["endings"][ending] = fig["endings"].get(ending, 0) + 1
            problems = list(r["problems"])
            if not r["started"]:
                fig["not started"] += 1
                problems.append("the run did not start")
            if r["traceback"]:
                fig["tracebacks"] += 1
                problems.append("traceback in a node's output")
            expected = {"recorder_node": -signal.SIGKILL if ending == "kill" else 0,
                        "mpc_node": 0, "sim_node": 0}
            if r["codes"] != expected:
                fig["bad exit codes"] += 1
                problems.append(f"exit codes {r['codes']}")
            fig["sim seconds"].append(r.get("sim_seconds", 0.0))
            if ending == "kill":
                fig["kill runs"] += 1
                if not r["readable"]:
                    problems.append("killed recorder left an unreadable bag")
                elif r.get("last_log_ns") is not None:
                    lost = (r["kill_ns"] - r["last_log_ns"]) * 1e-9
                    fig["lost wall seconds"].append(lost)
                    fig["lost sim seconds"].append(lost * r.get("real_time_factor", math.nan))
                    if lost > flush_period + 0.5:
                        problems.append(f"lost {lost:.3f} s of data (flush_period "
                                        f"{flush_period} s)")
                    try:
                        summary = recover(run_dir / "bag", run_dir / "recovered")
                        fixed = BagReader(run_dir / "recovered")
                        if not fixed.truncated and summary["messages"] == fixed.message_count:
                            fig["recovered"] += 1
                    except Exception as exc:  # noqa: BLE001 - reported as a problem
                        problems.append(f"recover failed: {type(exc).__name__}: {exc}")
                fig["kill ok"] += not problems
            else:
                fig["clean runs"] += 1
                if not r["complete"]:
                    fig["incomplete"] += 1
                    problems.append("bag not complete after a clean stop")
                fig["clean ok"] += not problems
            if problems:
                fig["problems"].append({"run": k, "ending": ending, "problems": problems,
                                        "counts": r.get("counts"), "logs": r["logs"]})
            else:
                shutil.rmtree(run_dir, ignore_errors=True)
    finally:
        if not fig["problems"]:
            shutil.rmtree(work, ignore_errors=True)
        fig["work_dir"] = str(work)
    return fig


def test_recording_survives_clean_stops_and_a_killed_recorder():
    fig = recording_campaign(CI["clean_stops"], CI["kills"])
    print({k: v for k, v in fig.items() if k != "problems"})
    assert fig["problems"] == [], json.dumps(fig["problems"], indent=1)[-6000:]
    assert fig["clean ok"] == CI["clean_stops"] and fig["kill ok"] == CI["kills"]
    assert fig["recovered"] == CI["kills"]


def sigint_campaign(n: int, seed: int = 3, limit: float = 2.5) -> dict:
    """SIGINT to a lockstep mpc_node while it answers a flood of measurements (Ctrl-C during
    a run): it must publish its final safe command and exit 0 within ``limit`` s."""
    rng = random.Random(seed)
    fig = {"attempts": 0, "clean": 0, "ignored": 0, "bad exit": 0, "stop seconds": [],
           "safe_stop seen": 0, "interrupted solves logged": 0, "commands": 0,
           "non_finite": 0, "out_of_bounds": 0}
    for _ in range(n):
        fig["attempts"] += 1
        with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep"]) as proc, \
                ros_context() as ctx:
            client = Client(ctx, "sigint_injector")
            try:
                assert client.wait_for_mpc_node(), proc.output()
                stamp = client.handshake(0)
                # a moving target and noisy measurements keep the solver iterating
                client.pub_ref.publish(reference(0, n=200, dt=0.05, x=[
                    3.0 * math.sin(0.05 * k) for k in range(200)], z=-3.0))
                signal_at = time.monotonic() + rng.uniform(0.1, 0.6)
                sent = exited = None
                while exited is None and time.monotonic() < signal_at + 5.0:
                    n_c = len(client.controls)
                    for _ in range(10):     # a burst keeps the node busy for ~20 ms
                        client.measurement(stamp, MEASURED, [rng.gauss(0.0, 0.2) for _ in
                                                             range(6)])
                        stamp += 20 * MS
                    if sent is None and time.monotonic() >= signal_at:
                        time.sleep(rng.uniform(0.0, 0.01))     # lands within the burst
                        proc.popen.send_signal(signal.SIGINT)
                        sent = time.monotonic()
                    client.spin_until(lambda: len(client.controls) >= n_c + 10
                                      or proc.popen.poll() is not None, 0.5)
                    if proc.popen.poll() is not None:
                        exited = time.monotonic()
                client.spin_for(0.1)
                for _, msg in client.controls:
                    check_command(msg, fig)
                if any(m.header.frame_id == "safe_stop" for _, m in client.controls):
                    fig["safe_stop seen"] += 1
            finally:
                client.close()
            if exited is None:
                fig["ignored"] += 1
                code = proc.stop(signal.SIGKILL)
            else:
                code = proc.popen.returncode
                fig["stop seconds"].append(exited - sent)
            out, err = proc.output()
            fig["interrupted solves logged"] += (out + err).count("Solver interrupted")
            if code != 0:
                fig["bad exit"] += 1
            elif exited - sent <= limit and "Traceback" not in out + err:
                fig["clean"] += 1
        shutil.rmtree(proc.dir, ignore_errors=True)
    return fig


def test_sigint_stops_a_busy_mpc_node():
    """OSQP installs its own SIGINT handler while it solves ("Solver interrupted" on stdout):
    a SIGINT landing in a solve never reaches the node's handler, which keeps running (the
    recording campaign saw mpc_node ignore 8 of 120 SIGINTs until SIGKILLed 10 s later)."""
    fig = sigint_campaign(CI["sigint"])
    print({k: v for k, v in fig.items()})
    assert fig["ignored"] == 0 and fig["bad exit"] == 0, fig
    assert fig["clean"] == fig["attempts"] == fig["safe_stop seen"], fig
    assert fig["non_finite"] == 0 and fig["out_of_bounds"] == 0


# ============================================================================ 5. corrupted bags
HUGE_LENGTHS = (2**64 - 1, 2**63, 2**40, 2**32 - 1, 2**31, 10**12)


def corrupted_copies(data: bytes, n: int, seed: int = 5) -> list[tuple[str, bytes]]:
    """``n`` corrupted variants: truncations at (and around) record boundaries, 1-4 byte flips,
    absurd values in record length fields and in the first length fields of each record's
    body (chunk sizes, string and map lengths), and a few whole-file oddities."""
    rng = random.Random(seed)
    recs = top_records(data)
    cases: list[tuple[str, bytes]] = [
        ("empty file", b""), ("magic only", data[:8]), ("magic twice", data[:8] * 2),
        ("garbage", bytes(rng.randrange(256) for _ in range(4096))),
        ("header only", data[:recs[1][0]]), ("no closing magic", data[:-8]),
        ("doubled", data + data), ("reversed records", data[:8] + data[8:-8][::-1] + data[-8:]),
    ]
    kinds = ["truncate", "flip", "length"]
    while len(cases) < n:
        kind = kinds[len(cases) % 3]
        offset, opcode, length = rng.choice(recs)
        if kind == "truncate":
            cut = rng.choice([offset, offset + 1, offset + 9, offset + 9 + length // 2,
                              offset + 9 + length - 1])
            cases.append((f"truncated at {cut} (record 0x{opcode:02x})", data[:cut]))
        elif kind == "flip":
            buf = bytearray(data)
            for _ in range(rng.randint(1, 4)):
                buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
            cases.append(("byte flips", bytes(buf)))
        else:
            buf = bytearray(data)
            value = rng.choice(HUGE_LENGTHS)
            if value & 0xFFFFFFFF == 0 and rng.random() < 0.5:
                value -= 1          # 2^63 - 1, 2^40 - 1: also absurd as a u32
            if rng.random() < 0.5 or length < 12:
                struct.pack_into("<Q", buf, offset + 1, value)
                where = "record length"
            else:
                # a u32/u64 length in the record body (e.g. a chunk's uncompressed size, a
                # compression or topic string length, a map length), at a 4-byte boundary
                inner = offset + 9 + 4 * rng.randrange(min(length, 64) // 4)
                if rng.random() < 0.5:
                    struct.pack_into("<I", buf, inner, value & 0xFFFFFFFF)
                else:
                    struct.pack_into("<Q", buf, inner, value)
                where = f"body field +{inner - offset - 9}"
            if bytes(buf) != data:      # (a value equal to the original is no corruption)
                cases.append((f"{where} of record 0x{opcode:02x} = {value}", bytes(buf)))
    return cases[:n]


def run_analyze(path: Path, timeout: float = 10.0) -> dict:
    """The ``analyze`` executable on ``path`` (its own process, ``timeout`` s cap)."""
    started = time.monotonic()
    try:
        p = subprocess.run([executable("analyze"), str(path), "--json"], capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"code": None, "hang": True, "traceback": False, "stderr": "",
                "seconds": time.monotonic() - started}
    out = {"code": p.returncode, "hang": False, "traceback": "Traceback" in p.stderr + p.stdout,
           "stderr": p.stderr[-1000:], "seconds": time.monotonic() - started,
           "warning": "warning:" in p.stderr, "json": None}
    if p.returncode == 0:
        try:
            out["json"] = bool(json.loads(p.stdout))
        except ValueError:
            out["json"] = False
    return out


def corrupt_bag_campaign(n: int, seed: int = 5, workers: int = 2) -> dict:
    data = (SAMPLE_BAG / "sample_0.mcap").read_bytes()
    cases = corrupted_copies(data, n, seed)
    work = Path(tempfile.mkdtemp(prefix="quad_corrupt_bags_"))
    fig = {"bags": len(cases), "exit 0 (partial, warning)": 0, "exit 2 (clean error)": 0,
           "exit 0 without warning": 0, "other exit": 0, "tracebacks": 0, "hangs": 0,
           "bad json": 0, "multi-line errors": 0, "max seconds": 0.0, "failures": []}

    def one(k: int) -> tuple[str, dict]:
        name, blob = cases[k]
        path = work / f"case{k:04d}.mcap"
        path.write_bytes(blob)
        result = run_analyze(path)
        path.unlink()
        return name, result

    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            for name, r in pool.map(one, range(len(cases))):
                fig["max seconds"] = max(fig["max seconds"], r["seconds"])
                bad = None
                if r["hang"]:
                    fig["hangs"] += 1
                    bad = "hang"
                elif r["traceback"]:
                    fig["tracebacks"] += 1
                    bad = "traceback"
                elif r["code"] == 0:
                    if r["warning"]:
                        fig["exit 0 (partial, warning)"] += 1
                    else:
                        fig["exit 0 without warning"] += 1
                        bad = "exit 0 without a warning"
                    if not r["json"]:
                        fig["bad json"] += 1
                        bad = "exit 0 without a JSON report"
                elif r["code"] == 2:
                    fig["exit 2 (clean error)"] += 1
                    lines = r["stderr"].strip().splitlines()
                    if len(lines) != 1 or not lines[0].startswith("analyze: "):
                        fig["multi-line errors"] += 1
                        bad = "exit 2 with a multi-line message"
                else:
                    fig["other exit"] += 1
                    bad = f"exit code {r['code']}"
                if bad:
                    fig["failures"].append({"case": name, "why": bad,
                                            "stderr": r["stderr"][-500:]})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return fig


def test_corrupted_copies_of_the_sample_bag_through_the_analyze_cli():
    assert run_analyze(SAMPLE_BAG)["code"] == 0     # the intact bag is analysed
    fig = corrupt_bag_campaign(CI["corrupt_bags"])
    print({k: v for k, v in fig.items() if k != "failures"})
    assert fig["failures"] == [], json.dumps(fig["failures"], indent=1)[-6000:]
    assert fig["exit 0 (partial, warning)"] > 0 and fig["exit 2 (clean error)"] > 0


@pytest.mark.parametrize("command", [["analyze", "--json"], ["bag", "info"]])
def test_bag_clis_into_a_closed_pipe_print_no_traceback(command):
    """`analyze BAG | head` and `python -m quad_mpc.bag info BAG | head`: the reader closes the
    pipe early; the tool must end without a traceback (analyze: exit 1, no message)."""
    if command[0] == "analyze":
        argv = [executable("analyze"), str(SAMPLE_BAG), *command[1:]]
    else:
        argv = [sys.executable, "-m", "quad_mpc.bag", command[1], str(SAMPLE_BAG)]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    p.stdout.close()               # like `| head` having exited before the tool writes
    err = p.stderr.read().decode()
    p.wait(60)
    assert "Traceback" not in err, err
    assert p.returncode in (0, 1), (p.returncode, err)
