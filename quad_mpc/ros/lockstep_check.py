"""``lockstep-check``: does a controller speak the lockstep protocol (docs/protocol.md)?

Usage::

    lockstep-check [--steps N] [--timeout S] -- <controller executable> [args...]

The check plays the simulator side (:class:`quad_mpc.lockstep.SimulatorSide`, a
:class:`quad_sim.simulator.Simulator` hovering the default vehicle) and the reference source (a
hover reference, latched) in the default namespace ``/quad``, starts the controller as a child
process (a bare name is looked up on PATH, then among this package's executables) and prints
one line per requirement of the specification once the check is done::

    PASS  handshake: ...
    FAIL  re-send answered: ...

Requirements: the handshake (the announcement confirmed with its token, Ts and protocol
version), every measurement answered with a control of its stamp, the run token kept on every
command and the sequence numbers counting 1, 2, ..., a re-sent measurement answered with the same
command, foreign traffic (another token's measurement and announcement) ignored, a final safe
command (frame_id ``safe_stop``) and exit code 0 on SIGINT, and a second start of the controller
against an announcement of another protocol version refused (no confirmation).

Exit code 0 if every requirement passed, 1 if any failed, 2 for a usage error or a controller
that cannot be started. The controller's output goes to a fresh directory whose path is
printed first. The announcement
names no vehicle parameters, so a controller of any vehicle model agrees with it. Every DDS
participant uses the project's loopback-only profile (:mod:`quad_mpc.ros.dds`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PROG = "lockstep-check"
EPILOG = "example: lockstep-check -- mpc_node --ros-args -p mpc.N:=10"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0].split(": ", 1)[1],
                                epilog=EPILOG)
    p.add_argument("--steps", type=int, default=20, help="control steps to run (>= 12)")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="wall seconds to wait for the controller's confirmation (its start)")
    p.add_argument("--answer-timeout", type=float, default=10.0,
                   help="wall seconds a control may take")
    p.add_argument("command", nargs=argparse.REMAINDER,
                   help="after --: the controller executable and its arguments")
    return p


def _resolve(command: list[str]) -> list[str]:
    """The controller's argv: a bare name on PATH, else this package's executable."""
    exe = command[0]
    if os.sep not in exe and shutil.which(exe) is None:
        from quad_mpc.ros.process import LaunchError, executable
        try:
            exe = str(executable(exe))
        except LaunchError:
            pass
    return [exe, *command[1:]]


class Rig:
    """The simulator side and the reference source on the graph, in one rclpy node."""

    def __init__(self, ctx, ts: float = 0.02) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from quad_msgs.msg import ControlInput, Measurement, ReferenceTrajectory
        from std_msgs.msg import String

        from quad_mpc.ros import conversions as cv
        from quad_mpc.ros.qos import DATA, LATCHED, PAIRED_INPUT
        from quad_mpc.topics import NAMESPACE, NAMES
        from quad_mpc.trajectories import SampledTrajectory

        self.cv, self.String, self.ts = cv, String, ts
        self.node = Node("lockstep_check", namespace=NAMESPACE, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        n = self.node
        self.pub_run = n.create_publisher(String, NAMES["run_config"], LATCHED)
        self.pub_meas = n.create_publisher(Measurement, NAMES["measurement"], DATA)
        self.pub_ref = n.create_publisher(ReferenceTrajectory, NAMES["reference"], LATCHED)
        self.confirmations: list[str] = []
        self.controls: list[bytes] = []
        n.create_subscription(String, NAMES["controller"],
                              lambda m: self.confirmations.append(m.data), LATCHED)
        n.create_subscription(ControlInput, NAMES["control"], self.controls.append,
                              PAIRED_INPUT, raw=True)
        hover = SampledTrajectory(0.0, 1.0, [[0.0, 0.0, -1.0]] * 2, [0.0, 0.0], None)
        self.pub_ref.publish(cv.reference_to_msg(hover, 0, revision=1, name="hover"))

    def spin(self, until, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if until():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return until()

    def announce(self, text: str) -> None:
        self.pub_run.publish(self.String(data=text))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


class Check:
    """The requirements' outcomes, printed in the specification's order at the end."""

    NAMES = ("handshake", "stamps answered", "token kept", "re-send answered",
             "foreign ignored", "safe stop", "version mismatch refused")

    def __init__(self) -> None:
        self.results: dict[str, tuple[bool, str]] = {}

    def record(self, name: str, ok: bool, detail: str) -> None:
        self.results.setdefault(name, (ok, detail))

    def finish(self) -> int:
        """Print every requirement (one not decided: FAIL); 1 if any failed, else 0."""
        for name in self.NAMES:
            ok, detail = self.results.get(
                name, (False, "not reached (an earlier requirement failed)"))
            print(f"{'PASS' if ok else 'FAIL'}  {name}: {detail}")
        failed = sum(not self.results.get(n, (False,))[0] for n in self.NAMES)
        print(f"{len(self.NAMES) - failed} of {len(self.NAMES)} requirements passed",
              flush=True)
        return 1 if failed else 0


class ControllerStartError(OSError):
    """The controller executable cannot be started (the message says why)."""


def _start(argv: list[str], log: Path) -> subprocess.Popen:
    out = open(log, "w")  # noqa: SIM115 - the child holds it; closed with the process
    try:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                                start_new_session=True)
    except OSError as exc:
        out.close()
        raise ControllerStartError(f"cannot start {argv[0]}: {exc.strerror}") from None


def _signal(proc: subprocess.Popen, sig: int) -> None:
    """``sig`` to the controller's process group (its own session: a wrapper's children too)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    """SIGINT, then after ``timeout`` s SIGKILL; returns the exit code."""
    if proc.poll() is None:
        _signal(proc, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            _signal(proc, signal.SIGKILL)
            proc.wait(5)
    return proc.returncode


def _tail(log: Path, n: int = 3, about: str = "") -> str:
    """The last ``n`` lines of a log (the last one that mentions ``about``, if any does)."""
    lines = log.read_text(errors="replace").strip().splitlines() if log.exists() else []
    named = [line for line in lines if about and about in line]
    return " | ".join(named[-1:] if named else lines[-n:])


def run_check(argv: list[str], steps: int, start_timeout: float, answer_timeout: float,
              logs: Path) -> int:
    """Run every requirement against the controller ``argv``; returns the exit code."""
    import numpy as np

    from quad_mpc.lockstep import PROTOCOL_VERSION, SimulatorSide
    from quad_mpc.testing.graph import ros_context
    from quad_mpc.stamps import draw_token
    from quad_sim.params import VehicleParams
    from quad_sim.plant import Plant
    from quad_sim.sensor import Sensor
    from quad_sim.simulator import Simulator

    check = Check()
    with ros_context() as ctx:
        rig = Rig(ctx)
        try:
            side = SimulatorSide(rig.ts, 0.01, draw_token(), timeout=answer_timeout,
                                 control_readers=1)
            sim = Simulator(Plant(VehicleParams()), Sensor(), np.array([0, 0, -1.0] + [0.0] * 9),
                            side.ts_ns, 10_000_000, duration_ns=steps * side.ts_ns)
            indices = bytes(sim.sensor.indices)
            rig.announce(side.announcement().to_json())
            proc = _start(argv, logs / "controller.log")
            try:
                _conform(check, rig, side, sim, indices, proc, steps, start_timeout,
                         answer_timeout, logs / "controller.log")
            finally:
                _stop(proc)
            # a second start: an announcement of another protocol version must be refused
            if check.results.get("handshake", (False,))[0]:
                _version_refused(check, rig, side, argv, start_timeout, PROTOCOL_VERSION,
                                 logs / "controller-version.log")
        finally:
            rig.close()
    return check.finish()


def _conform(check, rig, side, sim, indices, proc, steps, start_timeout, answer_timeout,
             log) -> None:
    from quad_mpc.frames import SAFE_STOP_FRAME

    cv = rig.cv
    verdicts = []
    # ------------------------------------------------------------------ handshake
    def confirmed() -> bool:
        while rig.confirmations:
            verdicts.append(side.on_confirmation(rig.confirmations.pop(0)))
        return side.confirmed or proc.poll() is not None or any(
            v.kind in ("version", "refused") for v in verdicts)
    rig.spin(confirmed, start_timeout)
    if not side.confirmed:
        said = "; ".join(v.message for v in verdicts) or "no confirmation"
        exited = f", exit code {proc.returncode}" if proc.poll() is not None else ""
        check.record("handshake", False, f"{said} within {start_timeout:g} s{exited} "
                                         f"(controller: {_tail(log)})")
        return
    rig.spin(lambda: rig.pub_meas.get_subscription_count() >= 1
             and rig.node.count_publishers(rig.node.resolve_topic_name("control")) >= 1,
             start_timeout)
    check.record("handshake", True, f"{side.controller_node} confirmed token "
                                    f"{side.run_token}, Ts {side.control_period} s, protocol "
                                    f"version {side.announcement().protocol_version}")
    side.start()
    rig.controls.clear()
    answered, commands, bad_token, bad_sequence = 0, [], [], []
    numbered = [0]   # the last sequence number of a command taken
    resend_at, foreign_at = 3, 6
    u_hold = None

    def send(measurement) -> bytes:
        seq = side.measurement_sent(measurement.t_ns, time.monotonic())
        data = cv.measurement_to_cdr(indices, measurement.y, measurement.t_ns,
                                     side.run_token, seq)
        rig.pub_meas.publish(data)
        return data

    def take_controls():
        """Every control received: screened and applied by the protocol rules."""
        nonlocal u_hold
        while rig.controls:
            data = rig.controls.pop(0)
            c = cv.control_from_cdr(data)
            commands.append((c, data))
            if c.run_token != side.run_token:
                bad_token.append(c.run_token)
            screen = side.screen_control(c.run_token, c.stamp_ns, c.sequence, c.frame_id)
            if screen.kind != "take":
                continue
            if c.sequence != numbered[0] + 1:
                bad_sequence.append((c.sequence, numbered[0] + 1))
            numbered[0] = c.sequence
            if side.accept_control(c.stamp_ns, time.monotonic(), sim.t_ns,
                                   c.sequence).kind == "apply":
                u_hold = cv.control_values(c)

    measurement = sim.measure()
    k = 0
    while measurement is not None and k < steps:
        if k == foreign_at:
            _foreign(check, rig, side, measurement, indices, take_controls, commands)
        data = send(measurement)
        if not rig.spin(lambda: (take_controls(), side.awaiting_ns is None)[1],
                        answer_timeout):
            break
        answered += 1
        if k == resend_at:
            _resend(check, rig, side, data, measurement.t_ns, take_controls, commands)
        measurement = sim.advance(u_hold).measurement
        k += 1
    check.record("stamps answered", answered == steps,
                 f"{answered} of {steps} measurements answered with a control of their stamp"
                 + ("" if answered == steps else
                    f" (none for t={side.awaiting_ns * 1e-9:.3f} s within {answer_timeout:g} "
                    f"s; rejected: {side.guard.summary()})"))
    check.record("token kept", not bad_token and not bad_sequence,
                 "every command carried the run token and the numbers 1, 2, ..."
                 if not bad_token and not bad_sequence else
                 f"commands with other tokens {sorted(set(bad_token))[:3]}, numbers "
                 f"(got, expected) {bad_sequence[:3]}")
    # ------------------------------------------------------------------ safe stop
    _signal(proc, signal.SIGINT)
    safe = lambda: [c for c, _ in commands  # noqa: E731
                    if c.frame_id == SAFE_STOP_FRAME and c.run_token == side.run_token]
    rig.spin(lambda: (take_controls(), safe())[1] and proc.poll() is not None, 15.0)
    stopped = bool(safe()) and proc.poll() == 0
    check.record("safe stop", stopped, "a final command with frame_id safe_stop, then exit "
                 "code 0" if stopped else
                 f"{'a' if safe() else 'no'} safe_stop command; process "
                 f"{'exited ' + str(proc.returncode) if proc.poll() is not None else 'alive'}"
                 " within 15 s of SIGINT")


def _resend(check, rig, side, data, stamp, take_controls, commands) -> None:
    """The answered measurement again, unchanged: the same command must come again."""
    first = [d for c, d in commands if c.stamp_ns == stamp and c.run_token == side.run_token]
    before = side.repeats
    rig.pub_meas.publish(data)
    rig.spin(lambda: (take_controls(), side.repeats > before)[1], 3.0)
    again = [d for c, d in commands if c.stamp_ns == stamp and c.run_token == side.run_token]
    same = len(again) == len(first) + 1 and again[-1] == first[0]
    check.record("re-send answered", same, f"the re-sent measurement t={stamp * 1e-9:.3f} s "
                 "was answered with the same command (bytes and sequence number)" if same else
                 f"the re-sent measurement t={stamp * 1e-9:.3f} s got "
                 f"{len(again) - len(first)} answer(s) within 3 s"
                 + (" (not the same command)" if len(again) > len(first) else ""))


def _foreign(check, rig, side, measurement, indices, take_controls, commands) -> None:
    """Another run's announcement and a measurement of the awaited stamp with another token:
    neither may be answered."""
    cv = rig.cv
    other = random.getrandbits(64) | 1
    while other == side.run_token:
        other = random.getrandbits(64) | 1
    confirmations = len(rig.confirmations)
    rig.announce(dataclasses.replace(side.announcement(), run_token=other).to_json())
    n = len(commands)
    rig.pub_meas.publish(cv.measurement_to_cdr(indices, measurement.y, measurement.t_ns,
                                               other, 1))
    rig.spin(lambda: (take_controls(), False)[1], 1.0)
    rig.announce(side.announcement().to_json())   # this run's announcement stays latched
    answered = [c for c, _ in commands[n:] if c.stamp_ns == measurement.t_ns]
    confirmed_other = any(side.on_confirmation(t).kind == "foreign"
                          for t in rig.confirmations[confirmations:])
    ok = not answered and not confirmed_other
    check.record("foreign ignored", ok, "another token's measurement and announcement were "
                 "not answered" if ok else
                 f"{len(answered)} control(s) answered another token's measurement"
                 + ("; another run's announcement was confirmed" if confirmed_other else ""))


def _version_refused(check, rig, side, argv, start_timeout, version, log) -> None:
    from quad_mpc.stamps import draw_token

    token = draw_token()
    wrong = dataclasses.replace(side.announcement(), run_token=token,
                                protocol_version=version + 1)
    rig.confirmations.clear()
    rig.announce(wrong.to_json())
    proc = _start(argv, log)
    try:
        # refused: it exits, or it reads the announcement and stays silent (3 s)
        rig.spin(lambda: bool(rig.confirmations) or proc.poll() is not None
                 or rig.pub_run.get_subscription_count() > 0, start_timeout)
        rig.spin(lambda: bool(rig.confirmations) or proc.poll() is not None, 3.0)
        confirmed = [t for t in rig.confirmations if str(token) in t]
        exited = proc.poll()
    finally:
        _stop(proc)
    said = f" (exit code {exited}: {_tail(log, 1, 'version')})" if exited is not None else ""
    check.record("version mismatch refused", not confirmed,
                 f"an announcement of protocol version {version + 1} was not confirmed{said}"
                 if not confirmed else
                 f"the controller confirmed an announcement of protocol version {version + 1}")


def main(args: list[str] | None = None) -> int:
    parser = _parser()
    ns = parser.parse_args(sys.argv[1:] if args is None else args)
    command = ns.command[1:] if ns.command[:1] == ["--"] else ns.command
    if not command:
        parser.print_usage(sys.stderr)
        print(f"{PROG}: error: give the controller after --, e.g. {EPILOG[9:]}",
              file=sys.stderr)
        return 2
    if ns.steps < 12:
        print(f"{PROG}: error: --steps must be at least 12, got {ns.steps}", file=sys.stderr)
        return 2
    from quad_mpc.ros.dds import configure_dds

    configure_dds()   # this process and the controller: the loopback-only profile
    argv = _resolve(command)
    if shutil.which(argv[0]) is None:
        print(f"{PROG}: error: {argv[0]}: no such executable (a path, a name on PATH or one "
              "of this package's executables, e.g. mpc_node)", file=sys.stderr)
        return 2
    logs = Path(tempfile.mkdtemp(prefix="lockstep_check_"))
    print(f"controller: {' '.join(argv)} (its output: {logs})", flush=True)
    try:
        return run_check(argv, ns.steps, ns.timeout, ns.answer_timeout, logs)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except ControllerStartError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
