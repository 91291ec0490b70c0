"""Recording integrity: runs stopped by SIGINT at random times and recorders killed by SIGKILL
(optionally beside CPU hogs): what a kill loses, how soon messages are on disk, and whether the
killed bag, once reindexed, is read by rosbags and python ``mcap``'s indexed reader."""

from __future__ import annotations

import math
import random
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from quad_mpc.ros import conversions as cv
from quad_mpc.bag import BagReader, reindex
from quad_mpc.topics import TOPICS
from quad_mpc.testing import Proc, ros_context, wait_for_output
from quad_mpc.ros.nodes.recorder_node import parse_first_on_disk
from quad_mpc.ros.qos import RECORD
from quad_msgs.msg import QuadState

from bench.cpu_hogs import cpu_hogs
from quad_mpc.testing.faults import MS

#: What a SIGKILL may lose [s, wall clock]: messages received in the last LOSS_LIMIT seconds.
LOSS_LIMIT = 0.25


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


def finish(proc: Proc) -> tuple[str, str]:
    """Stop ``proc`` if it still runs (SIGKILL), return its output, remove its log files."""
    if proc.popen.poll() is None:
        proc.stop(signal.SIGKILL)
    out, err = proc.output()
    proc.close()
    shutil.rmtree(proc.dir, ignore_errors=True)
    return out, err


#: When a kill comes [s after the run started]: drawn uniformly from this window.
KILL_WINDOW = (0.3, 3.0)


def recording_run(directory: Path, rng: random.Random, ending: str,
                  kill_window: tuple[float, float] = KILL_WINDOW,
                  recorder_params: dict | None = None) -> dict:
    """One run of sim_node + mpc_node + recorder_node (lockstep), ended by ``ending``:
    "orchestrated" (SIGINT to mpc_node, recorder_node, then sim_node, as ``reproduce`` does),
    "simultaneous" (SIGINT to all three at once, like Ctrl-C on a launch) or "kill" (SIGKILL to
    the recorder ``kill_window`` s into the run, then SIGINT to the others).
    ``recorder_params``: extra recorder_node parameters (name -> value)."""
    args = (directory, rng, ending, kill_window, recorder_params or {})
    if ending == "kill":
        with _StateObserver() as observer:
            result = _recording_run(*args)
        result["observed"] = dict(observer.seen)
        return result
    return _recording_run(*args)


class _StateObserver:
    """A second subscriber to /quad/state in this process: the wall time each stamp arrived.
    What a kill lost is judged against it (the recorder's own bag cannot show what it never
    wrote)."""

    def __init__(self) -> None:
        self.seen: dict[int, int] = {}
        self._stop = threading.Event()

    def __enter__(self) -> "_StateObserver":
        self._ctx = ros_context()
        ctx = self._ctx.__enter__()
        self._node = Node("kill_observer", context=ctx)
        self._node.create_subscription(
            QuadState, TOPICS["state"],
            lambda m: self.seen.setdefault(cv.time_to_ns(m.header.stamp), time.time_ns()),
            RECORD)
        self._executor = SingleThreadedExecutor(context=ctx)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.02)

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._executor.shutdown()
        self._node.destroy_node()
        self._ctx.__exit__(None, None, None)


def _recording_run(directory: Path, rng: random.Random, ending: str,
                   kill_window: tuple[float, float], recorder_params: dict) -> dict:
    bag = directory / "bag"
    extra = [a for k, v in recorder_params.items() for a in ("-p", f"{k}:={v}")]
    rec = Proc("recorder_node", ["--ros-args", "-p", f"output_dir:={bag}", *extra])
    mpc = Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep",
                            "-p", "start_without_reference:=true"])
    sim = Proc("sim_node", ["--ros-args", "-p",
                            f"min_state_subscribers:={2 if ending == 'kill' else 1}",
                            "-p", "min_measurement_subscribers:=2", "-p", "start_delay:=0.5"])
    procs = {"recorder_node": rec, "mpc_node": mpc, "sim_node": sim}
    result = {"ending": ending, "codes": {}, "traceback": False, "started": False}
    # from the recorder's start: its first message (e.g. a latched one) may come before the run
    poll = first_on_disk_poller(bag)
    try:
        result["started"] = wait_for_output(sim, "starting the run", 60.0)
        wait = rng.uniform(0.1, 2.5) if ending != "kill" else rng.uniform(*kill_window)
        time.sleep(wait)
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
        try:
            out, _ = poll.communicate(timeout=5.0)
            result["first_on_disk_ns"] = int(out) if out.strip() else None
        except subprocess.TimeoutExpired:
            poll.kill()
            poll.communicate()
        logs = []
        for name, p in procs.items():
            out, err = finish(p)
            logs.append(f"--- {name}\n{out}{err}")
            if name == "recorder_node":
                # logged by the recorder the moment each topic's first message was flushed
                result["self_first_on_disk"] = parse_first_on_disk(out + err)
                result["self_first_on_disk_cpu"] = parse_first_on_disk(out + err, cpu=True)
            if "Traceback" in out + err:
                result["traceback"] = True
        result["logs"] = "\n".join(logs)[-4000:]
    result.update(check_bag(bag, ending))
    return result


def kill_loss(result: dict) -> float:
    """Wall seconds lost to the kill: from the arrival (at the observer) of the first state the
    bag lacks, among those that arrived before the kill, to the kill; 0 if none is missing."""
    kill_ns, recorded = result["kill_ns"], set(result.get("state_stamps", ()))
    missing = [t for stamp, t in result["observed"].items()
               if t < kill_ns and stamp not in recorded]
    return (kill_ns - min(missing)) * 1e-9 if missing else 0.0


#: Polls a bag directory (argv[1]) for a complete MCAP Chunk record (the first messages) for
#: at most argv[2] s and prints the wall time [ns] it was found. Only the records before the
#: chunk are read (a header and schemas: a few KB). Its own process: in the campaign's, the
#: observer's executor holds the GIL for thousands of states a second and delayed the poll by
#: most of a second.
FIRST_CHUNK_POLL = r"""
import struct, sys, time
from pathlib import Path

def chunk_on_disk(bag):
    for mcap in bag.glob("*.mcap"):
        with open(mcap, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                return False
            while True:
                head = f.read(9)
                if len(head) < 9:
                    return False
                length = struct.unpack("<Q", head[1:])[0]
                if head[0] == 0x06:
                    f.seek(length - 1, 1)
                    return len(f.read(1)) == 1
                f.seek(length, 1)
    return False

bag, until = Path(sys.argv[1]), time.monotonic() + float(sys.argv[2])
while time.monotonic() < until:
    try:
        if chunk_on_disk(bag):
            print(time.time_ns())
            break
    except OSError:
        pass
    time.sleep(0.005)
"""


def first_on_disk_poller(bag: Path, seconds: float = 60.0) -> subprocess.Popen:
    """Start polling ``bag`` for its first chunk (:data:`FIRST_CHUNK_POLL`); read the wall time
    [ns] from its stdout once it exited (empty: not within ``seconds``)."""
    return subprocess.Popen([sys.executable, "-c", FIRST_CHUNK_POLL, str(bag), str(seconds)],
                            stdout=subprocess.PIPE, text=True)


def readable_elsewhere(bag: Path) -> list[str]:
    """Problems rosbags and python mcap's indexed (summary) reader have with ``bag``."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    problems = []
    expected = BagReader(bag).message_count
    try:
        with Reader(bag) as rb:
            n = sum(1 for _ in rb.messages())
        if n != expected:
            problems.append(f"rosbags read {n} of {expected} messages")
    except Exception as exc:  # noqa: BLE001 - the finding
        problems.append(f"rosbags: {type(exc).__name__}: {exc}")
    try:
        (mcap_file,) = bag.glob("*.mcap")
        with open(mcap_file, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            n = sum(1 for _ in reader.iter_messages())
        if summary is None or summary.statistics.message_count != expected or n != expected:
            problems.append(f"python mcap: summary {summary is not None}, {n} of {expected}")
    except Exception as exc:  # noqa: BLE001 - the finding
        problems.append(f"python mcap: {type(exc).__name__}: {exc}")
    return problems


def _tail_skew(reader: BagReader, cutoff_ns: int) -> float:
    """Wall seconds [s] between the recorder's reception of the first message stamped after
    ``cutoff_ns`` on a grid topic and of the last message of the bag (0: none after it)."""
    topics = [TOPICS[k] for k in ("state", "clock", "odom", "measurement", "control",
                                  "status")]
    tail, last = None, None
    for topic in topics:
        for stamp, m in zip(_stamps(reader, topic), reader.messages(topic)):
            last = max(last or 0, m.publish_time_ns)
            if stamp > cutoff_ns:
                tail = m.publish_time_ns if tail is None else min(tail, m.publish_time_ns)
    return (last - tail) * 1e-9 if tail is not None else 0.0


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
    if len(set(answered)) != len(answered):
        problems.append("a measurement answered twice")
    shorter, longer = sorted((status, answered), key=len)
    # a kill: either tail may be longer (reception lag, judged by tail_skew below)
    if longer[:len(shorter)] != shorter or len(longer) - len(shorter) > (
            0 if ending == "orchestrated" else 1 if ending == "simultaneous" else math.inf):
        problems.append("status stamps differ from the answered control stamps")
    if ending == "orchestrated":
        # Nothing was in flight when the recorder stopped: everything the sim published is in.
        if not set(answered) <= set(meas):
            problems.append("a control answers no recorded measurement")
        if not (len(state) == len(clock) == len(odom) == 2 * len(meas) - 1):
            problems.append(f"counts disagree: {out['counts']} (expected state = clock = "
                            f"odom = 2 measurement - 1)")
        if answered != meas[:len(answered)] or len(answered) + len(safe_stops) + 1 != len(meas):
            problems.append("every measurement but the last must be answered exactly once")
        if len(safe_stops) != 1:
            problems.append(f"{len(safe_stops)} safe_stop commands recorded (expected 1)")
    else:
        # Stopped while data was in flight: each topic is a gap-free prefix (the grids above),
        # the same up to the shortest one's end (every measurement up to there answered, no
        # answer without its measurement), and what one topic has beyond that end arrived
        # within the last ``tail_skew`` seconds of reception (what was still on its way to
        # the recorder on the other topics: under load, whole repair periods).
        streams = {"state": state, "clock": clock, "odom": odom, "measurement": meas,
                   "control": answered, "status": status}
        cutoff = min((s[-1] if s else -1) for s in streams.values())
        if [s for s in meas if s <= cutoff] != [s for s in answered if s <= cutoff]:
            problems.append(f"the answered controls are not the recorded measurements up to "
                            f"t = {cutoff * 1e-9:.3f} s")
        out["tail_skew"] = _tail_skew(reader, cutoff)
    if ending == "kill":
        # publish_time: the wall-clock reception time (log times are simulated)
        times = [m.publish_time_ns for m in reader.messages()]
        out["last_receive_ns"] = max(times) if times else None
        out["first_receive_ns"] = min(times) if times else None
        out["state_stamps"] = state
        if state and len(state) > 1:
            wall_state = [m.publish_time_ns for m in reader.messages(TOPICS["state"])]
            wall = (wall_state[-1] - wall_state[0]) * 1e-9
            out["real_time_factor"] = state[-1] * 1e-9 / wall if wall > 0 else math.nan
    return out


def recording_campaign(n_clean: int, n_kill: int, seed: int = 4,
                       loss_limit: float = LOSS_LIMIT, hogs: int = 0,
                       kill_window: tuple[float, float] = KILL_WINDOW,
                       recorder_params: dict | None = None) -> dict:
    """``n_clean`` SIGINT-stopped runs and ``n_kill`` recorder SIGKILLs (``kill_window`` s
    into the run), beside ``hogs`` CPU-bound processes. A kill losing more than ``loss_limit``
    wall seconds of received messages, or whose topics' tails differ by more than that, is a
    problem (tests pass a limit with a margin for their load: the 0.25 s figure is the
    bench's). ``recorder_params``: extra recorder_node parameters."""
    rng = random.Random(seed)
    fig = {"clean runs": 0, "clean ok": 0, "kill runs": 0, "kill ok": 0, "not started": 0,
           "tracebacks": 0, "bad exit codes": 0, "incomplete": 0, "problems": [],
           "lost wall seconds": [], "lost sim seconds": [], "recovered": 0,
           "readable elsewhere": 0, "first on disk seconds": [],
           "self first on disk seconds": [], "self first on disk slowest topic seconds": [],
           "self first on disk missing": 0, "self first on disk slowest topic cpu seconds": [],
           "kill after last on disk seconds": [], "sim seconds": [],
           "tail skew seconds": [],
           "endings": {}, "hogs": hogs, "loss limit": loss_limit}
    work = Path(tempfile.mkdtemp(prefix="quad_recording_campaign_"))
    with cpu_hogs(hogs):
        _campaign(fig, work, n_clean, n_kill, loss_limit,
                  lambda d, ending: recording_run(d, rng, ending, kill_window,
                                                  recorder_params))
    return fig


def _campaign(fig: dict, work: Path, n_clean: int, n_kill: int, loss_limit: float,
              run) -> None:
    try:
        plan = ["orchestrated" if k % 2 == 0 else "simultaneous" for k in range(n_clean)]
        plan += ["kill"] * n_kill
        for k, ending in enumerate(plan):
            run_dir = work / f"run{k:03d}"
            run_dir.mkdir()
            r = run(run_dir, ending)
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
            if r.get("tail_skew", 0.0) > loss_limit:
                problems.append(f"topics' tails differ by {r['tail_skew']:.3f} s of reception "
                                f"(limit {loss_limit} s): {r.get('counts')}")
            if ending == "kill":
                fig["kill runs"] += 1
                if not r["readable"]:
                    problems.append("killed recorder left an unreadable bag")
                elif r.get("last_receive_ns") is not None:
                    lost = kill_loss(r)
                    fig["lost wall seconds"].append(lost)
                    # an upper bound: also counts any pause of the run before the kill
                    fig["kill after last on disk seconds"].append(
                        (r["kill_ns"] - r["last_receive_ns"]) * 1e-9)
                    fig["lost sim seconds"].append(lost * r.get("real_time_factor", math.nan))
                    if lost > loss_limit:
                        problems.append(f"lost {lost:.3f} s of data (limit {loss_limit} s)")
                    fig["tail skew seconds"].append(r.get("tail_skew", 0.0))
                    if r.get("first_on_disk_ns") is not None:
                        fig["first on disk seconds"].append(
                            (r["first_on_disk_ns"] - r["first_receive_ns"]) * 1e-9)
                    own = r.get("self_first_on_disk") or {}
                    if own:   # the recording's first message, the slowest topic's first
                        fig["self first on disk seconds"].append(next(iter(own.values())))
                        slowest = max(own, key=own.get)
                        fig["self first on disk slowest topic seconds"].append(own[slowest])
                        fig["self first on disk slowest topic cpu seconds"].append(
                            r["self_first_on_disk_cpu"].get(slowest, math.nan))
                    else:
                        fig["self first on disk missing"] += 1
                    try:
                        summary = reindex(run_dir / "bag")
                        fixed = BagReader(run_dir / "bag")
                        if not fixed.truncated and summary["messages"] == fixed.message_count:
                            fig["recovered"] += 1
                        elsewhere = readable_elsewhere(run_dir / "bag")
                        fig["readable elsewhere"] += not elsewhere
                        problems.extend(elsewhere)
                    except Exception as exc:  # noqa: BLE001 - reported as a problem
                        problems.append(f"reindex failed: {type(exc).__name__}: {exc}")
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
