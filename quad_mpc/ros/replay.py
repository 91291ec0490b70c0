"""``replay``: play a bag back onto its topics, or re-run the controller against it.

Usage::

    replay BAG [--rate R | --fast] [--clock [HZ]] [--topics T ...] [--remap OLD:=NEW ...]
               [--start S] [--loop] [--delay S] [--wait-for-subscribers S]
               [--ack-timeout S] [--ros-args ...]
    replay BAG --regression [--tolerance TOL] [--step-timeout S] [--ros-args ...]

Playback publishes every recorded message's CDR bytes unchanged, in the order they are stored
(file order: for our recorder, reception order), each at its recorded log time relative to the
start, scaled by ``1/rate`` (``--fast``: no waiting). quad_mpc bags are logged in simulated time
(see recorder_node), so ``--rate 1`` plays a run at its real, simulated pace. Works for
quad_mpc bags and for bags recorded by rosbag2 with MCAP storage, for any message type installed
here (the class is imported from the recorded type name, ``quad_msgs/msg/QuadState`` ->
``quad_msgs.msg``). Each
publisher's QoS follows the recorded ``offered_qos_profiles``: reliable unless a publisher was
best effort, transient local if every publisher was (latched topics such as /quad/reference),
depth as recorded (default 10). Nothing is published before the subscribers are discovered
unless you wait for them (``--wait-for-subscribers``, ``--delay``); at the end replay waits up to
``--ack-timeout`` seconds for the last messages to be acknowledged.

Regression mode starts a fresh ``mpc_node`` process (resolved like ``ros2 run``) with the
parameters recorded under ``mpc_node`` in the bag's ``run_config`` metadata, feeds it the
recorded ``/quad/reference`` and then, in lockstep, every recorded ``/quad/measurement``
(``/quad/state`` at the control instants for ``estimator_mode: passthrough``), waiting for each
answer on ``/quad/control``, and compares the answers with the recorded controls of the same
stamp. Measurements the recorded controller never answered (no control or status of their
stamp was recorded) are not fed. Both run in the current ROS environment: nothing else may
publish on the controller's input topics meanwhile (use another ROS_DOMAIN_ID to be sure).

A bag its recorder never closed (killed: no metadata.yaml) is first reindexed in place, as
``python -m quad_mpc.bag reindex`` does, and a note on stderr says so.

Exit codes: 0 success (regression: every compared step within ``--tolerance``), 1 regression
differences (or the fresh controller stopped answering), 2 unusable input (bad options, bag
unreadable or lacking what the mode needs, controller failed to start), 130 interrupted
(SIGINT; 143 for SIGTERM). Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Sequence

import yaml

EXIT_OK, EXIT_DIFFERENT, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

PROG = "replay"

#: Wall seconds waited after --wait-for-subscribers saw every subscriber.
SUBSCRIBER_SETTLE = 0.25


class _UsageError(Exception):
    """Bad command line (exit 2)."""


class _BadInput(Exception):
    """The bag or the environment cannot serve the request (exit 2)."""


class _Interrupted(Exception):
    """SIGINT/SIGTERM arrived."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's code)
        self.print_usage(sys.stderr)
        raise _UsageError(message)


def _number(kind: str, positive: bool = False, nonneg: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{kind} must be finite, got {text!r}")
        if positive and value <= 0.0:
            raise argparse.ArgumentTypeError(f"{kind} must be > 0, got {text!r}")
        if nonneg and value < 0.0:
            raise argparse.ArgumentTypeError(f"{kind} must be >= 0, got {text!r}")
        return value
    parse.__name__ = kind
    return parse


def _remap(text: str) -> tuple[str, str]:
    old, sep, new = text.partition(":=")
    if not sep or not old.startswith("/") or not new.startswith("/"):
        raise argparse.ArgumentTypeError(f"remap must be /old:=/new (absolute names), got "
                                         f"{text!r}")
    return old, new


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Play a rosbag2 MCAP bag back onto its topics "
                     "with the recorded timing, or (--regression) re-run mpc_node on the "
                     "recorded measurements and compare its controls with the recorded ones.",
                     epilog="ROS arguments go after --ros-args. Exit codes: 0 ok, 1 regression "
                     "differences, 2 bad input, 130 interrupted.")
    parser.add_argument("bag", help="bag directory or .mcap file")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=_number("rate", positive=True), default=1.0,
                       help="playback speed relative to the log times (quad_mpc bags: "
                       "simulated time; default 1.0 = the run's real pace)")
    speed.add_argument("--fast", action="store_true", help="publish as fast as possible")
    parser.add_argument("--clock", type=_number("clock rate", positive=True), nargs="?",
                        const=40.0, default=None, metavar="HZ",
                        help="publish /clock from the log times (default 40 Hz, and before "
                        "every message with --fast), unless /clock is replayed from the bag")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="replay only these recorded topics")
    parser.add_argument("--remap", nargs="+", type=_remap, default=[], metavar="OLD:=NEW",
                        help="publish recorded topic OLD on NEW")
    parser.add_argument("--start", type=_number("start offset", nonneg=True), default=0.0,
                        metavar="S", help="skip the first S seconds (log time) of the bag")
    parser.add_argument("--loop", action="store_true", help="repeat until interrupted")
    parser.add_argument("--delay", type=_number("delay", nonneg=True), default=0.0,
                        metavar="S", help="wall seconds to wait before the first message")
    parser.add_argument("--ack-timeout", type=_number("timeout", nonneg=True), default=1.0,
                        metavar="S", help="at the end, wait up to S seconds in total for the "
                        "subscribers to acknowledge the last messages (default 1.0)")
    parser.add_argument("--wait-for-subscribers", type=_number("timeout", nonneg=True),
                        default=None, metavar="S",
                        help="wait up to S seconds until every topic has a subscriber")
    reg = parser.add_argument_group("regression mode")
    reg.add_argument("--regression", action="store_true",
                     help="re-run a fresh mpc_node on the recorded inputs and compare")
    reg.add_argument("--tolerance", type=_number("tolerance"), default=0.0,
                     help="largest accepted |u_fresh - u_recorded| per channel (default 0: "
                     "bit-identical)")
    reg.add_argument("--step-timeout", type=_number("step timeout", positive=True),
                     default=5.0, metavar="S", help="wall seconds to wait for each answer")
    reg.add_argument("--startup-timeout", type=_number("startup timeout", positive=True),
                     default=30.0, metavar="S",
                     help="wall seconds to wait for the fresh mpc_node to connect")
    return parser


# ============================================================================ QoS and types
_RELIABILITY = {1: "reliable", 2: "best_effort"}
_DURABILITY = {1: "transient_local", 2: "volatile"}


def _policy_name(value: Any, numeric: dict[int, str]) -> str:
    if isinstance(value, bool):
        return ""
    if isinstance(value, int):
        return numeric.get(value, "")
    return str(value).strip().lower()


def playback_qos(qos_yaml: str):
    """A publisher QoSProfile from recorded ``offered_qos_profiles`` (rosbag2's adaptation).

    Reliable unless some publisher was best effort; transient local only if every publisher
    was; keep_last with the largest recorded depth (10 if none is known). Accepts the string
    and the older integer enum spellings.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        profiles = yaml.safe_load(qos_yaml) if qos_yaml else []
    except yaml.YAMLError:
        profiles = []
    if not isinstance(profiles, list):
        profiles = []
    profiles = [p for p in profiles if isinstance(p, dict)]
    reliabilities = [_policy_name(p.get("reliability"), _RELIABILITY) for p in profiles]
    durabilities = [_policy_name(p.get("durability"), _DURABILITY) for p in profiles]
    depths = [p.get("depth") for p in profiles]
    depths = [d for d in depths if isinstance(d, int) and not isinstance(d, bool) and d > 0]
    latched = bool(profiles) and all(d == "transient_local" for d in durabilities)
    best_effort = any(r == "best_effort" for r in reliabilities)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(depths) if depths else 10,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


# ============================================================================ runtime
class _Runtime:
    """rclpy context + signal flag; ``sleep`` raises _Interrupted on a signal."""

    def __init__(self, ros_argv: Sequence[str]) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from quad_mpc.ros.dds import configure_dds

        self.stop = threading.Event()
        self.signum = 0
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)
        configure_dds()
        try:
            rclpy.init(args=list(ros_argv), signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - RCLError: bad --ros-args
            raise _BadInput(f"cannot initialize ROS: {exc}") from None

    def _on_signal(self, signum, frame) -> None:  # noqa: ARG002 - handler signature
        self.signum = signum
        self.stop.set()

    def check(self) -> None:
        if self.stop.is_set():
            raise _Interrupted()

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0 and self.stop.wait(seconds):
            raise _Interrupted()
        self.check()

    def close(self) -> None:
        import rclpy

        rclpy.try_shutdown()


def _read_bag(path: str):
    from quad_mpc.bag import BagReader, reindex_if_unclosed

    note = reindex_if_unclosed(path)
    if note:
        print(f"{PROG}: note: {note}", file=sys.stderr)
    reader = BagReader(path)     # raises BagError only
    for warning in reader.warnings:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    if reader.message_count == 0:
        raise _BadInput(f"{path}: the bag contains no readable message")
    return reader


# ============================================================================ playback
class Player:
    """Publishes a bag's messages with their recorded relative timing."""

    def __init__(self, node, reader, args: argparse.Namespace, runtime: _Runtime) -> None:
        from rosgraph_msgs.msg import Clock

        from quad_mpc.bag import message_class
        from quad_sim.errors import ConfigError

        self.node, self.reader, self.args, self.runtime = node, reader, args, runtime
        recorded = reader.topics
        if args.topics:
            unknown = sorted(set(args.topics) - set(recorded))
            if unknown:
                raise _BadInput(f"topics not in the bag: {', '.join(unknown)} (it has "
                                f"{', '.join(sorted(recorded))})")
            recorded = {t: recorded[t] for t in args.topics}
        remap = dict(args.remap)
        meta = reader.channel_metadata
        self.publishers: dict[str, Any] = {}
        for topic, type_name in recorded.items():
            if not type_name:
                print(f"{PROG}: warning: {topic} has no schema; skipped", file=sys.stderr)
                continue
            try:
                cls = message_class(type_name)
            except ConfigError as exc:
                print(f"{PROG}: warning: {topic} skipped: {exc}", file=sys.stderr)
                continue
            qos = playback_qos(meta.get(topic, {}).get("offered_qos_profiles", ""))
            self.publishers[topic] = node.create_publisher(cls, remap.get(topic, topic), qos)
        if not self.publishers:
            raise _BadInput("no topic of the bag can be replayed here")
        self.clock_pub = None
        self.clock_period = 0.0
        if args.clock is not None and "/clock" not in self.publishers:
            from quad_mpc.ros.qos import DATA

            self.clock_pub = node.create_publisher(Clock, remap.get("/clock", "/clock"), DATA)
            self.clock_period = 1.0 / args.clock
        self._clock_msg = Clock
        self.counts = {topic: 0 for topic in self.publishers}

    def wait_for_subscribers(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            missing = [t for t, p in self.publishers.items() if p.get_subscription_count() < 1]
            if not missing or time.monotonic() >= deadline:
                break
            self.runtime.sleep(0.02)
        if missing:
            print(f"{PROG}: warning: no subscriber after {timeout} s on: "
                  f"{', '.join(missing)}", file=sys.stderr)
        else:
            # The publishers see their subscribers; give the subscribers as long to see the
            # publishers (until then a reliable reader drops the data, and a volatile writer
            # re-sends it only on its next heartbeat, 3 s by default).
            self.runtime.sleep(SUBSCRIBER_SETTLE)

    def _publish_clock(self, log_ns: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(log_ns), 1_000_000_000)
        self.clock_pub.publish(msg)
        self._last_clock = time.monotonic()

    def play_once(self) -> int:
        start_ns = (self.reader.start_time_ns or 0) + round(self.args.start * 1e9)
        rate = self.args.rate
        fast = self.args.fast
        wall0 = time.monotonic()
        self._last_clock = -math.inf
        sent = 0
        for message in self.reader.messages(list(self.publishers)):
            self.runtime.check()
            if message.log_time_ns < start_ns:
                continue
            offset = (message.log_time_ns - start_ns) * 1e-9 / rate
            if not fast:
                while True:
                    remaining = wall0 + offset - time.monotonic()
                    if remaining <= 0.0:
                        break
                    if self.clock_pub is not None:
                        now = time.monotonic()
                        if now - self._last_clock >= self.clock_period:
                            bag_ns = start_ns + round((now - wall0) * rate * 1e9)
                            self._publish_clock(min(bag_ns, message.log_time_ns))
                        remaining = min(remaining, self.clock_period)
                    self.runtime.sleep(remaining)
            if self.clock_pub is not None and (
                    fast or time.monotonic() - self._last_clock >= self.clock_period):
                self._publish_clock(message.log_time_ns)
            self.publishers[message.topic].publish(message.data)
            self.counts[message.topic] += 1
            sent += 1
        return sent

    def finish(self) -> None:
        from rclpy.duration import Duration

        deadline = time.monotonic() + self.args.ack_timeout
        for pub in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def play(reader, args: argparse.Namespace, runtime: _Runtime) -> int:
    from rclpy.node import Node

    node = Node("replay")
    try:
        player = Player(node, reader, args, runtime)
        if args.wait_for_subscribers is not None:
            player.wait_for_subscribers(args.wait_for_subscribers)
        runtime.sleep(args.delay)
        started = time.monotonic()
        loops = 0
        while True:
            sent = player.play_once()
            loops += 1
            if not args.loop or sent == 0:
                break
        player.finish()
        elapsed = time.monotonic() - started
        total = sum(player.counts.values())
        print(f"{PROG}: published {total} messages in {elapsed:.3f} s"
              + (f" ({loops} loops)" if args.loop else ""))
        for topic, count in player.counts.items():
            print(f"  {topic}: {count}")
    finally:
        node.destroy_node()
    return EXIT_OK


# ============================================================================ regression
class _FreshController:
    """A fresh mpc_node process with the recorded parameters."""

    def __init__(self, params: dict[str, Any]) -> None:
        from quad_mpc.ros.process import LaunchError, NodeProcess

        self.dir = Path(tempfile.mkdtemp(prefix="quad_replay_"))
        try:
            self.proc = NodeProcess("mpc_node", self.dir, params=params)
        except LaunchError as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise _BadInput(str(exc)) from None

    def alive(self) -> bool:
        return self.proc.alive()

    def last_lines(self, n: int = 3) -> str:
        return self.proc.last_lines(n)

    def stop(self) -> int:
        # mpc_node ends within 2.5 s of a SIGINT (its final command waits <= 1 s for acks);
        # a replay interrupted by Ctrl-C then exits within 5 s however the node behaves.
        code = self.proc.stop(timeout=3.0)
        self.proc.close()
        if code == 0:   # its params file and log are only worth keeping after a failure
            shutil.rmtree(self.dir, ignore_errors=True)
        else:
            print(f"{PROG}: the fresh mpc_node exited with code {code}; its log: "
                  f"{self.proc.out_path}", file=sys.stderr)
        return code


def _ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _recorded_parameters(reader) -> dict[str, Any]:
    record = reader.metadata.get("run_config", {})
    if "mpc_node" not in record:
        print(f"{PROG}: warning: the bag has no run_config metadata with mpc_node parameters;"
              " the fresh mpc_node runs with its defaults", file=sys.stderr)
        return {}
    try:
        params = json.loads(record["mpc_node"])
    except ValueError:
        try:
            params = yaml.safe_load(record["mpc_node"])
        except yaml.YAMLError as exc:
            raise _BadInput(f"run_config['mpc_node'] is neither JSON nor YAML: {exc}") from None
    if not isinstance(params, dict):
        raise _BadInput(f"run_config['mpc_node'] must be a mapping of ROS parameters, got "
                        f"{type(params).__name__}")
    return params


def regression(reader, args: argparse.Namespace, runtime: _Runtime) -> int:
    import numpy as np
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message

    from quad_mpc.ros.qos import DATA, LATCHED
    from quad_mpc.topics import TOPICS
    from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory

    params = _recorded_parameters(reader)
    if params.get("mode", "lockstep") != "lockstep":
        raise _BadInput(f"regression needs a lockstep recording; the mpc_node ran in mode "
                        f"{params.get('mode')!r}")
    passthrough = params.get("estimator_mode", "kalman") == "passthrough"
    input_topic = TOPICS["state"] if passthrough else TOPICS["measurement"]
    input_type = QuadState if passthrough else Measurement
    ref_topic, control_topic = TOPICS["reference"], TOPICS["control"]
    status_topic = TOPICS["status"]

    def stamp_of(data: bytes, cls) -> int:
        return _ns(deserialize_message(data, cls).header.stamp)

    # Recorded controls: the first one of each stamp (with its log time).
    recorded: dict[int, tuple[np.ndarray, int]] = {}
    references: list[tuple[int, bytes]] = []
    inputs: list[tuple[int, bytes, int]] = []
    recorded_status: dict[int, tuple[str, int]] = {}   # stamp -> (OSQP status, iterations)
    # Orders are file positions (reception order), not log times: on the simulated time axis
    # a reference received before the run's first /clock and the first control share time 0.
    for order, message in enumerate(reader.messages([input_topic, ref_topic, control_topic,
                                                     status_topic])):
        if message.topic == status_topic:
            status = deserialize_message(message.data, MpcStatus)
            recorded_status.setdefault(_ns(status.header.stamp),
                                       (status.solver_status, status.iterations))
        elif message.topic == control_topic:
            msg = deserialize_message(message.data, ControlInput)
            stamp = _ns(msg.header.stamp)
            if stamp not in recorded:
                recorded[stamp] = (np.array([msg.u1, msg.u2, msg.u3, msg.u4]), order)
        elif message.topic == ref_topic:
            references.append((order, message.data))
        else:
            inputs.append((stamp_of(message.data, input_type), message.data, order))
    # An input with neither a recorded control nor a recorded status of its stamp never
    # reached the recorded controller (e.g. published before it had matched the simulator):
    # feeding it would start the fresh one from a different estimate. In passthrough mode
    # only the states of the control instants are answered at all.
    if not inputs:
        raise _BadInput(f"the bag has no {input_topic} messages to feed the controller")
    if not recorded:
        raise _BadInput(f"the bag has no {control_topic} messages to compare with")
    answered = set(recorded) | (set() if passthrough else set(recorded_status))
    skipped = sum(1 for item in inputs if item[0] not in answered)
    inputs = [item for item in inputs if item[0] in answered]
    if not inputs:
        raise _BadInput(f"no recorded {input_topic} message has a recorded answer")

    controller = _FreshController(params)
    node = Node("replay_regression")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    answers: dict[int, np.ndarray] = {}

    def on_control(msg: ControlInput) -> None:
        answers.setdefault(_ns(msg.header.stamp), np.array([msg.u1, msg.u2, msg.u3, msg.u4]))

    sub = node.create_subscription(ControlInput, control_topic, on_control, DATA)
    fresh_status: dict[int, tuple[str, int]] = {}

    def on_status(msg: MpcStatus) -> None:
        fresh_status.setdefault(_ns(msg.header.stamp), (msg.solver_status, msg.iterations))

    node.create_subscription(MpcStatus, status_topic, on_status, DATA)
    pub_in = node.create_publisher(input_type, input_topic, DATA)
    pub_ref = node.create_publisher(ReferenceTrajectory, ref_topic, LATCHED)

    def spin_until(predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            runtime.check()
            if not controller.alive():
                raise _BadInput(f"mpc_node exited with code {controller.proc.returncode} "
                                f"{what}: {controller.last_lines()}")
            if time.monotonic() > deadline:
                raise TimeoutError(what)
            executor.spin_once(timeout_sec=0.01)

    try:
        try:
            spin_until(lambda: pub_in.get_subscription_count() > 0
                       and sub.get_publisher_count() > 0
                       and (not references or pub_ref.get_subscription_count() > 0),
                       args.startup_timeout, "while starting")
        except TimeoutError:
            raise _BadInput(f"the fresh mpc_node did not connect within "
                            f"{args.startup_timeout} s: {controller.last_lines()}") from None
        next_ref = 0
        diffs: list[np.ndarray] = []
        compared_stamps: list[int] = []
        unanswered = 0
        for stamp, data, order in inputs:
            # References reach the controller as they did in the recorded run: every one
            # recorded before this step's recorded answer is sent (and acknowledged) first.
            answered_at = recorded.get(stamp, (None, order))[1]
            while next_ref < len(references) and references[next_ref][0] < answered_at:
                pub_ref.publish(references[next_ref][1])
                pub_ref.wait_for_all_acked(Duration(seconds=args.step_timeout))
                next_ref += 1
                runtime.sleep(0.05)   # lets the controller's executor take it first
            pub_in.publish(data)
            try:
                spin_until(lambda: stamp in answers, args.step_timeout,
                           f"answering t={stamp * 1e-9:.6f} s")
            except TimeoutError:
                unanswered += 1
                print(f"{PROG}: no answer for t={stamp * 1e-9:.6f} s within "
                      f"{args.step_timeout} s; stopping", file=sys.stderr)
                break
            if stamp in recorded:
                diffs.append(np.abs(answers[stamp] - recorded[stamp][0]))
                compared_stamps.append(stamp)
        if compared_stamps:     # the last status follows the last control
            try:
                spin_until(lambda: compared_stamps[-1] in fresh_status, 0.5, "")
            except TimeoutError:
                pass
    finally:
        # Our subscription goes first: the controller's final safe command then has nobody to
        # wait for (its on_stop waits for acknowledgements, up to 1 s).
        executor.shutdown()
        node.destroy_node()
        controller.stop()

    if not diffs:
        print(f"{PROG}: no step could be compared", file=sys.stderr)
        return EXIT_DIFFERENT
    d = np.vstack(diffs)
    worst = d.max(axis=0)
    over = np.flatnonzero(np.any(d > args.tolerance, axis=1))
    print(f"{PROG}: regression: {len(diffs)} steps compared (fresh mpc_node vs recorded "
          f"{control_topic}), {len(inputs) - len(diffs) - unanswered} inputs without a "
          f"recorded control, {unanswered} unanswered")
    if skipped and not passthrough:
        print(f"  {skipped} recorded {input_topic} message(s) not fed: the recorded "
              "controller never answered them (no control or status with their stamp)")
    print("  max |u_fresh - u_recorded|: " + ", ".join(
        f"u{i + 1} {worst[i]:.3e}" for i in range(4)) + " (N, N, N, N m)")
    if over.size or unanswered:
        first = (f", first at t={compared_stamps[over[0]] * 1e-9:.6f} s" if over.size
                 else "")
        print(f"  DIFFERENT: {over.size} steps exceed the tolerance {args.tolerance:g}"
              f"{first}" + (f"; {unanswered} step(s) unanswered" if unanswered else ""))
        # Hints: the solver's wall-clock time limit makes results depend on the machine load.
        both = [s for s in compared_stamps if s in recorded_status and s in fresh_status]
        iters = sum(recorded_status[s][1] != fresh_status[s][1] for s in both)
        limited = sum(any("time limit" in status[s][0].lower()
                          for status in (recorded_status, fresh_status)) for s in both)
        if both:
            print(f"  OSQP iterations differ at {iters} of {len(both)} steps; {limited} "
                  "solves (recorded or fresh) stopped at the solver time limit "
                  "(mpc.time_limit, wall clock: results then depend on the machine load)")
        return EXIT_DIFFERENT
    kind = "bit-identical" if args.tolerance == 0.0 else f"within {args.tolerance:g}"
    print(f"  OK: every step {kind}")
    return EXIT_OK


# ============================================================================ main
def _err(text: str) -> None:
    print(f"{PROG}: {' '.join(str(text).split())}", file=sys.stderr)


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(replay's own arguments, the ``--ros-args ... [--]`` sections).

    Not ``rclpy.utilities.remove_ros_args``: rcl also takes a bare ``old:=new`` outside
    ``--ros-args`` as a (deprecated) remap rule, which would swallow ``--remap old:=new``.
    """
    own: list[str] = []
    ros: list[str] = []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == "--":
            in_ros = False
        else:
            (ros if in_ros else own).append(arg)
    return own, ros


def main(argv: Sequence[str] | None = None) -> int:
    from quad_mpc.bag import BagError
    from quad_mpc.ros.process import signals_raising
    from quad_sim.errors import QuadError

    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(own)
        if args.tolerance < 0.0:
            parser.error(f"--tolerance must be >= 0, got {args.tolerance:g}")
    except _UsageError as exc:
        _err(exc)
        return EXIT_BAD_INPUT
    runtime = None
    try:
        with signals_raising():      # until the runtime's own handlers are up
            reader = _read_bag(args.bag)
        runtime = _Runtime([PROG, *ros])
        if args.regression:
            return regression(reader, args, runtime)
        return play(reader, args, runtime)
    except _Interrupted:
        return 128 + (runtime.signum if runtime is not None else signal.SIGINT)
    except KeyboardInterrupt as exc:
        return 128 + getattr(exc, "signum", signal.SIGINT)
    except (BagError, _BadInput) as exc:
        _err(exc)
        return EXIT_BAD_INPUT
    except QuadError as exc:
        _err(exc)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - one line, not a traceback
        if os.environ.get("QUAD_MPC_DEBUG"):
            raise
        _err(f"unexpected error: {type(exc).__name__}: {exc}")
        return EXIT_DIFFERENT
    finally:
        if runtime is not None:
            runtime.close()


if __name__ == "__main__":
    sys.exit(main())
