"""Regression: a fresh ``mpc_node`` against the recorded measurements, answer by answer."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from quad_mpc.ros.replay.common import BadInput, EXIT_DIFFERENT, EXIT_OK, PROG, Runtime


class _FreshController:
    """A fresh mpc_node process with the recorded parameters."""

    def __init__(self, params: dict[str, Any]) -> None:
        from quad_mpc.ros.process import LaunchError, NodeProcess

        self.dir = Path(tempfile.mkdtemp(prefix="quad_replay_"))
        try:
            self.proc = NodeProcess("mpc_node", self.dir, params=params)
        except LaunchError as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise BadInput(str(exc)) from None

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


def _recorded_parameters(reader, ns: str) -> dict[str, Any]:
    from quad_mpc.analysis.extract import vehicle_config

    record = vehicle_config(reader.metadata.get("run_config", {}), ns, [])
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
            raise BadInput(f"run_config['mpc_node'] is neither JSON nor YAML: {exc}") from None
    if not isinstance(params, dict):
        raise BadInput(f"run_config['mpc_node'] must be a mapping of ROS parameters, got "
                        f"{type(params).__name__}")
    return params


def regression(reader, args: argparse.Namespace, runtime: Runtime) -> int:
    """Every vehicle of the bag (or ``--namespace``'s) in turn; the worst exit code."""
    from quad_mpc.ros.replay.common import vehicle_namespace
    from quad_mpc.topics import NAMESPACE, vehicles

    if args.namespace:
        found = [vehicle_namespace(reader, args.namespace)]
    else:
        found = vehicles(reader.topics) or [NAMESPACE]
    codes = []
    for ns in found:
        if len(found) > 1:
            print(f"{PROG}: vehicle {ns}")
        codes.append(_regression(reader, args, runtime, ns))
    return max(codes)


def _regression(reader, args: argparse.Namespace, runtime: Runtime, ns: str) -> int:
    """The fresh controller runs in the default namespace whatever the recorded vehicle's
    (nothing else runs meanwhile); the bag is read in the vehicle's."""
    import numpy as np
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message

    from quad_mpc.ros.qos import DATA, LATCHED
    from quad_mpc.topics import TOPICS, topics_in
    from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory

    params = _recorded_parameters(reader, ns)
    if params.get("mode", "lockstep") != "lockstep":
        raise BadInput(f"regression needs a lockstep recording; the mpc_node ran in mode "
                        f"{params.get('mode')!r}")
    passthrough = params.get("estimator_mode", "kalman") == "passthrough"
    bag = topics_in(ns)                # names in the bag
    input_key = "state" if passthrough else "measurement"
    input_topic, input_type = bag[input_key], QuadState if passthrough else Measurement
    ref_topic, control_topic, status_topic = bag["reference"], bag["control"], bag["status"]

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
        raise BadInput(f"the bag has no {input_topic} messages to feed the controller")
    if not recorded:
        raise BadInput(f"the bag has no {control_topic} messages to compare with")
    answered = set(recorded) | (set() if passthrough else set(recorded_status))
    skipped = sum(1 for item in inputs if item[0] not in answered)
    inputs = [item for item in inputs if item[0] in answered]
    if not inputs:
        raise BadInput(f"no recorded {input_topic} message has a recorded answer")

    # Nothing publishes /clock here: on sim time (the nodes' default) the fresh controller's
    # clock would stay at 0 and it would refuse every measurement more than stamp_tolerance
    # ahead of it as from the future. In lockstep its stamp checks need no clock.
    controller = _FreshController({**params, "use_sim_time": False})
    node = Node("replay_regression")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    answers: dict[int, np.ndarray] = {}

    def on_control(msg: ControlInput) -> None:
        answers.setdefault(_ns(msg.header.stamp), np.array([msg.u1, msg.u2, msg.u3, msg.u4]))

    sub = node.create_subscription(ControlInput, TOPICS["control"], on_control, DATA)
    fresh_status: dict[int, tuple[str, int]] = {}

    def on_status(msg: MpcStatus) -> None:
        fresh_status.setdefault(_ns(msg.header.stamp), (msg.solver_status, msg.iterations))

    node.create_subscription(MpcStatus, TOPICS["status"], on_status, DATA)
    pub_in = node.create_publisher(input_type, TOPICS[input_key], DATA)
    pub_ref = node.create_publisher(ReferenceTrajectory, TOPICS["reference"], LATCHED)

    def spin_until(predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            runtime.check()
            if not controller.alive():
                raise BadInput(f"mpc_node exited with code {controller.proc.returncode} "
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
            raise BadInput(f"the fresh mpc_node did not connect within "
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
