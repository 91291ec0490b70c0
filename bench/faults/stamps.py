"""Time integrity and floods (see ``bench/faults/__init__.py``, campaign 6).

``injection_campaign``: the same lockstep run of ``sim_node`` + ``mpc_node`` (own processes) is
flown twice: once clean, once while the campaign's node injects well-formed but wrong messages:
measurements (to the controller) and controls (to the simulator) whose stamps are duplicates of
an instant already handled, older ones (a replay of the clean run's measurements and of wrong
controls), far in the future, at the int32-seconds maximum or beyond it (sent as the wire carries
it: wrapped to -2^31 s), and references whose revision is old or whose stamps overflow. Each
injection is stamped relative to the control instant before the last one the campaign saw on
``/quad/state``, which both nodes have already handled (lockstep); these carry the run's own
token (copied from ``/quad/run_config``, the worst case: the token does not stop them, the stamp
rules must). Two more kinds are stamped at the instant being handled and the next one, which the
stamp rules alone would accept: *foreign* publishers (another run's random token, or none) and
a *replayed earlier run* (the messages of a run flown before with another initial state, with
that run's token and sequence numbers): only the pairing stops them. Figures: how many reached
the estimator or the plant (the nodes' accepted counts beyond the clean run), the nodes'
per-cause counters, and whether the states are bit-identical.

``flood_campaign``: 5,000 measurements with increasing stamps as fast as one publisher can send
them to a lockstep ``mpc_node``; every one must be answered or reported lost
(``MpcStatus.messages_lost_total``), and the node must stay alive. ``control_flood_campaign``:
5,000 controls of a foreign controller at once into a lockstep run: every one rejected
(``foreign``) or counted lost (gaps in the flooder's sequence numbers), the run unharmed
(bit-identical).
"""

from __future__ import annotations

import random
import re
import shutil
import time

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.duration import Duration

from quad_mpc.lockstep import announced_token
from quad_mpc.ros import conversions as cv
from quad_mpc.testing import Proc, ros_context, wait_for_output
from quad_mpc.ros.qos import DATA, LATCHED, PAIRED_INPUT
from quad_mpc.topics import TOPICS
from quad_msgs.msg import ControlInput, Measurement, QuadState
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from quad_mpc.testing.faults import (FaultInjector, MEASURED, MS, hover_reference,
                                     stop_and_report)

S = 1_000_000_000
TS_NS = 20 * MS
#: Wrong stamps (with the run's own token) and wrong senders (stamps the rules would accept).
STAMP_KINDS = ("duplicate", "replayed run", "future", "int32 max", "wrapped overflow")
SENDER_KINDS = ("foreign", "replayed earlier run")
KINDS = STAMP_KINDS + SENDER_KINDS
#: The earlier run replayed into the dirty one (another initial state: other values).
EARLIER_INITIAL = "[-0.4,0.6,-1.2,0.,0.,0.,0.,0.,0.,0.,0.,0.]"
REFERENCE_REVISION = 5


def _stamp(ns: int, kind: str) -> Time:
    """A stamp as an attacker would put it on the wire (no range check)."""
    if kind == "int32 max":
        return Time(sec=2 ** 31 - 1, nanosec=ns % S)
    if kind == "wrapped overflow":      # the setter takes it; CDR carries the low 32 bits
        return Time(sec=2 ** 31 + (ns // S) % 1000, nanosec=ns % S)
    return cv.ns_to_time(ns)


class Injector:
    """Publishes wrong messages relative to the last control instant seen on /quad/state.

    ``token()`` is the dirty run's token (from its run configuration); ``earlier`` the
    recorded run to replay: {"token": int, "measurements": {stamp: Measurement},
    "controls": {stamp: ControlInput}}."""

    def __init__(self, client: FaultInjector, clean_states: dict[int, np.ndarray], seed: int,
                 token, earlier: dict | None = None) -> None:
        self.client, self.rng, self.clean = client, random.Random(seed), clean_states
        self.token, self.earlier = token, earlier
        self.pub_u = client.node.create_publisher(ControlInput, TOPICS["control"], DATA)
        self.sent = {"measurements": 0, "controls": 0, "references": 0}
        self.kinds = {k: 0 for k in KINDS if k in STAMP_KINDS or earlier is not None}

    def stamp_for(self, kind: str, last: int) -> int:
        if kind in ("duplicate", "int32 max", "wrapped overflow"):
            return last
        if kind == "replayed run":
            return self.rng.randrange(0, last // TS_NS) * TS_NS if last else -1
        if kind in SENDER_KINDS:       # being handled, or the next: the stamp rules let it in
            return last + self.rng.choice((1, 2)) * TS_NS
        return last + 2 * S + self.rng.randrange(S, 10 ** 6 * S)      # future

    def sender_token(self, kind: str) -> int:
        if kind == "foreign":
            return self.rng.choice((0, self.rng.getrandbits(64)))
        if kind == "replayed earlier run":
            return self.earlier["token"]
        return self.token()

    def flood_controls(self, last: int, n: int) -> float:
        """``n`` controls of a foreign controller at once, stamped from the instant being
        handled on; returns the seconds the publishing took."""
        started = time.monotonic()
        msg = ControlInput()
        msg.u1, msg.u2, msg.u3, msg.u4 = 30.0, 0.5, -0.5, 0.2
        msg.run_token = self.rng.getrandbits(64)
        for k in range(n):
            msg.header.stamp = cv.ns_to_time(last + (k + 1) * TS_NS)
            msg.sequence = k + 1
            self.pub_u.publish(msg)
        self.sent["controls"] += n
        return time.monotonic() - started

    def flood_measurements(self, last: int, n: int) -> float:
        """``n`` measurements of a foreign sensor (a random token) at once, stamped from the
        instant being handled on; returns the seconds the publishing took."""
        started = time.monotonic()
        msg = self.measurement("foreign", last)
        msg.run_token = self.rng.getrandbits(64) or 1
        for k in range(n):
            msg.header.stamp = cv.ns_to_time(last + (k + 1) * TS_NS)
            msg.sequence = k + 1     # numbered, as a sensor of another run numbers its own
            self.client.pub_meas.publish(msg)
        self.sent["measurements"] += n
        return time.monotonic() - started

    def measurement(self, kind: str, stamp: int) -> Measurement:
        if kind == "replayed earlier run" and stamp in self.earlier["measurements"]:
            return self.earlier["measurements"][stamp]
        msg = Measurement()
        msg.header.stamp = _stamp(stamp, kind)
        msg.header.frame_id = cv.WORLD_NED
        msg.run_token = self.sender_token(kind)
        msg.indices = bytes(MEASURED)
        x = self.clean.get(stamp, np.zeros(12))
        y = x[MEASURED] if kind == "replayed run" else np.array(
            [0.0, 0.0, 5000.0, 0.5, -0.5, 3.0])         # far from the vehicle
        msg.values = [float(v) for v in y]
        return msg

    def control(self, kind: str, stamp: int) -> ControlInput:
        if kind == "replayed earlier run" and stamp in self.earlier["controls"]:
            return self.earlier["controls"][stamp]
        msg = ControlInput()
        msg.header.stamp = _stamp(stamp, kind)
        msg.header.frame_id = "base_frd"
        msg.run_token = self.sender_token(kind)
        msg.sequence = 0        # a sender that does not number its commands
        msg.u1, msg.u2, msg.u3, msg.u4 = 30.0, 0.5, -0.5, 0.2   # finite, wrong
        msg.valid_until = msg.header.stamp
        return msg

    def burst(self, last: int, n: int) -> None:
        """``n`` wrong messages of random kinds (a kind without a stamp yet is drawn again)."""
        kinds, done = list(self.kinds), 0
        while done < n:
            kind = self.rng.choice(kinds)
            stamp = self.stamp_for(kind, last)
            if stamp < 0:
                continue
            done += 1
            self.kinds[kind] += 1
            target = self.rng.random()
            if target < 0.48:
                self.client.pub_meas.publish(self.measurement(kind, stamp))
                self.sent["measurements"] += 1
            elif target < 0.96:
                self.pub_u.publish(self.control(kind, stamp))
                self.sent["controls"] += 1
            else:
                ref = hover_reference(0, n=20, z=-50.0, revision=self.rng.randint(
                    0, REFERENCE_REVISION))
                if kind in ("int32 max", "wrapped overflow"):
                    ref.header.stamp = _stamp(stamp, "wrapped overflow")
                    ref.revision = REFERENCE_REVISION + 1
                self.client.pub_ref.publish(ref)
                self.sent["references"] += 1


def _count(text: str, pattern: str) -> dict[str, int]:
    """The last 'N accepted; cause k, ...' summary after ``pattern`` in a node's log."""
    found = re.findall(pattern + r" (\d+) accepted; ([^;\n]*)", text)
    if not found:
        return {}
    accepted, causes = found[-1]
    out = {"accepted": int(accepted)}
    for part in causes.split(", "):
        name, _, value = part.rpartition(" ")
        if value.isdigit():
            out[name] = int(value)
    return out


def lockstep_run(duration: float, inject: int, seed: int = 11,
                 clean_states: dict[int, np.ndarray] | None = None,
                 flood_controls: int = 0, earlier: dict | None = None,
                 flood_measurements: int = 0,
                 initial: str = "[0.5,-0.3,-0.8,0.,0.,0.,0.,0.,0.,0.,0.,0.]") -> dict:
    """One lockstep run (sim_node + mpc_node); the states on the control grid and figures.

    ``inject``: about that many wrong messages in all, spread over the control instants the
    campaign sees (a campaign starved of CPU sees fewer: its bursts grow).

    ``flood_controls``, ``flood_measurements``: that many foreign controls / measurements at
    once, when the run is 0.2 s old.
    ``earlier``: a recorded run to replay among the injections (``fig["recorded"]`` of an
    earlier call)."""
    sim_args = ["--ros-args", "-p", "mode:=lockstep", "-p", f"duration:={duration}",
                "-p", "min_state_subscribers:=1", "-p", "on_timeout:=stop",
                "-p", f"plant.initial_state:={initial}"]
    mpc_args = ["--ros-args", "-p", "mode:=lockstep", "-p", "wait_for_reference:=true"]
    fig = {"states": {}, "injected": 0}
    with Proc("mpc_node", mpc_args) as mpc, ros_context() as ctx:
        client = FaultInjector(ctx, "stamp_injector")
        states: dict[int, np.ndarray] = {}
        last = [0]
        client.node.create_subscription(
            QuadState, TOPICS["state"],
            lambda m: states.__setitem__(cv.time_to_ns(m.header.stamp), cv.msg_to_state(m)),
            PAIRED_INPUT)     # keep-all: a client starved of CPU must not miss states
        # the newest instant drives the injections: a depth-1 /clock reader skips what a
        # client starved of CPU has not taken yet (the keep-all capture above does not)
        now = [0]
        client.node.create_subscription(
            Clock, TOPICS["clock"], lambda m: now.__setitem__(0, cv.time_to_ns(m.clock)),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        run = {"token": None, "measurements": {}, "controls": {}}
        client.node.create_subscription(
            String, TOPICS["run_config"],
            lambda m: run.__setitem__("token", announced_token(m.data)), LATCHED)
        client.node.create_subscription(
            Measurement, TOPICS["measurement"],
            lambda m: run["measurements"].__setitem__(cv.time_to_ns(m.header.stamp), m),
            PAIRED_INPUT)
        try:
            assert client.wait_for_mpc_node(), mpc.output()
            client.pub_ref.publish(hover_reference(0, n=100, z=-1.5,
                                                   revision=REFERENCE_REVISION))
            client.pub_ref.wait_for_all_acked(Duration(seconds=5.0))
            with Proc("sim_node", sim_args) as sim:
                injector = None
                if inject or flood_controls or flood_measurements:
                    injector = Injector(client, clean_states or {}, seed,
                                        lambda: run["token"] or 0, earlier)
                done = lambda: sim.popen.poll() is not None      # noqa: E731
                # a hung simulator is a finding, not a hung campaign (it ends a run on its own
                # within lockstep_timeout of a silent controller)
                deadline = time.monotonic() + 120.0 + 30.0 * duration
                while not done():
                    if time.monotonic() > deadline:
                        fig["sim_hung"] = True
                        sim.popen.kill()
                        break
                    client.spin_until(lambda: done() or now[0] // TS_NS * TS_NS > last[0],
                                      0.5)
                    instant = now[0] // TS_NS * TS_NS
                    if instant <= last[0]:
                        continue
                    last[0] = instant
                    # the clock at t_k comes once the sim applied the control for t_k - Ts:
                    # both nodes handled that instant; t_k itself may still be on its way.
                    # Injections start once the sim reads the injector's controls.
                    if injector is not None and instant >= TS_NS and inject and \
                            injector.pub_u.get_subscription_count() >= 2:
                        # spread over the first half of the run: a campaign starved of CPU,
                        # that sees the run's instants late, still injects all of them
                        left = max(1, (round(duration * S) // 2 - instant) // TS_NS - 1)
                        todo = inject - sum(injector.kinds.values())
                        injector.burst(instant - TS_NS, max(0, -(-todo // left)))
                    if flood_controls and instant >= 10 * TS_NS and not fig.get("flooded"):
                        fig["flooded"] = injector.flood_controls(instant, flood_controls)
                        fig["flood during the run"] = not done()
                    if flood_measurements and instant >= 10 * TS_NS and not fig.get("flooded"):
                        fig["flooded"] = injector.flood_measurements(instant,
                                                                     flood_measurements)
                    if flood_measurements and fig.get("flooded") and not done():
                        # The run went on after the flood: mpc_node has taken all of it, or
                        # answered AFTER_FLOOD more instants since the flood was sent (its one
                        # executor takes the queued flood before those measurements).
                        after = fig.setdefault("flood sent by instant", instant)
                        if _accounted(client) >= flood_measurements \
                                or instant >= after + AFTER_FLOOD * TS_NS:
                            fig["flood during the run"] = True
                # take what is still queued (a client starved of CPU lags behind the run)
                seen, deadline = -1, time.monotonic() + 30.0
                while seen != len(states) and time.monotonic() < deadline:
                    seen = len(states)
                    client.spin_for(0.5)
                fig["sim_exit"] = sim.popen.wait(30)
                out, err = sim.output()
                fig["sim_controls"] = _count(out + err, "control stamps:")
                lost = re.findall(r"control messages lost: (\d+) of the controller's, (\d+) "
                                  r"of foreign senders", out + err)
                fig["sim_gaps"] = int(lost[-1][0]) if lost else None
                fig["sim_lost"] = int(lost[-1][1]) if lost else None
                numbered = re.findall(r"foreign numbers up to (\d+)", out + err)
                fig["sim_numbered"] = int(numbered[-1]) if numbered else None
                resent = re.findall(r"measurements re-sent: (\d+), repeated answers dropped: "
                                    r"(\d+)", out + err)
                fig["sim_resent"] = tuple(map(int, resent[-1])) if resent else None
                fig["sim_traceback"] = "Traceback" in out + err
                fig["sim_log_tail"] = (out + err)[-3000:]
                shutil.rmtree(sim.dir, ignore_errors=True)
            run["controls"] = {cv.time_to_ns(m.header.stamp): m for _, m in client.controls
                               if m.run_token == run["token"]}
            fig["recorded"] = run
            fig["statuses"] = len(client.statuses)
            fig["mpc_alive"] = mpc.popen.poll() is None
            if client.statuses:
                s = client.statuses[-1][1]
                fig["mpc_status"] = {k: getattr(s, k) for k in (
                    "rejected_inputs_total", "stamp_rejections_total", "rejected_out_of_range",
                    "rejected_duplicate", "rejected_out_of_order", "rejected_stale",
                    "rejected_future", "rejected_foreign", "messages_lost_total")}
            if injector is not None:
                fig["injected"] = sum(injector.sent.values())
                fig["sent"] = dict(injector.sent)
                fig["kinds"] = dict(injector.kinds)
        finally:
            client.close()
        stop_and_report(mpc, fig)
        fig["mpc_measurements"] = _count(fig["log_tail"], "measurement stamps:")
        fig["mpc_references"] = _count(fig["log_tail"], "reference revisions:")
        gaps = re.findall(r"\((\d+) of foreign measurement senders\); re-sent measurements "
                          r"answered again: (\d+)", fig["log_tail"])
        fig["mpc_foreign_lost"], fig["mpc_repeats"] = map(int, gaps[-1]) if gaps else (None,
                                                                                      None)
        numbered = re.findall(r"foreign measurement numbers up to (\d+)", fig["log_tail"])
        fig["mpc_numbered"] = int(numbered[-1]) if numbered else None
    fig["states"] = states
    return fig


def injection_campaign(n_messages: int, duration: float = 4.0, seed: int = 11) -> dict:
    """An earlier run (another initial state), a clean lockstep run, then the clean run
    again with about ``n_messages`` injected (the earlier run replayed among them)."""
    earlier = lockstep_run(duration, 0, initial=EARLIER_INITIAL)
    clean = lockstep_run(duration, 0)
    grid = {t: x for t, x in clean["states"].items() if t % TS_NS == 0}
    steps = max(1, len(grid) - 2)
    dirty = lockstep_run(duration, n_messages, seed, grid, earlier=earlier["recorded"])
    a, b = clean["states"], dirty["states"]
    same_stamps = sorted(a) == sorted(b)
    identical = same_stamps and all(np.array_equal(a[t], b[t]) for t in a)
    sim_c, sim_d = clean["sim_controls"], dirty["sim_controls"]
    mpc_c, mpc_d = clean["mpc_measurements"], dirty["mpc_measurements"]
    sent = dirty.get("sent", {})
    reached_plant = sim_d.get("accepted", -1) - sim_c.get("accepted", 0)
    reached_estimator = mpc_d.get("accepted", -1) - mpc_c.get("accepted", 0)
    return {
        "steps": steps, "injected": dirty["injected"], "sent": sent,
        "kinds": dirty.get("kinds", {}),
        "states": len(b), "states bit-identical": identical, "same stamps": same_stamps,
        "reached the estimator": reached_estimator, "reached the plant": reached_plant,
        "reference revisions accepted beyond the clean run":
            dirty["mpc_references"].get("accepted", -1) - clean["mpc_references"].get(
                "accepted", 0),
        "sim rejections": {k: v for k, v in sim_d.items() if k != "accepted"},
        "foreign controls lost (sequence gaps)": dirty.get("sim_lost"),
        "controller's controls lost (sequence gaps)": (clean.get("sim_gaps"),
                                                       dirty.get("sim_gaps")),
        "tokens (earlier, clean, dirty)": tuple(r["recorded"]["token"]
                                                for r in (earlier, clean, dirty)),
        "mpc status": dirty.get("mpc_status", {}),
        "mpc measurement rejections": {k: v for k, v in mpc_d.items() if k != "accepted"},
        "mpc reference rejections": {k: v for k, v in dirty["mpc_references"].items()
                                     if k != "accepted"},
        "mpc rejections counted": sum(v for k, v in dirty["mpc_measurements"].items()
                                      if k not in ("accepted", "missing"))
        + sum(v for k, v in dirty["mpc_references"].items() if k != "accepted"),
        "sim exit codes": (clean["sim_exit"], dirty["sim_exit"]),
        "sim hung": sum(bool(f.get("sim_hung")) for f in (earlier, clean, dirty)),
        "mpc exit codes": (clean["exit_code"], dirty["exit_code"]),
        "tracebacks": sum(int(f["traceback"] or f["sim_traceback"])
                          for f in (earlier, clean, dirty)),
        "log_tail": dirty["log_tail"],
    }


#: Control instants the run must go on after a measurement flood was sent for the flood to
#: count as during the run (1 s at 50 Hz), when the controller's status has not yet shown all
#: of it: a client starved of CPU reads mpc_node's status late, not the run.
AFTER_FLOOD = 50


def _accounted(client: FaultInjector) -> int:
    """Foreign measurements mpc_node has rejected or counted lost (its last status): the
    whole flood has arrived once this reaches its size (gaps count up to the last arrival)."""
    if not client.statuses:
        return 0
    s = client.statuses[-1][1]
    return s.rejected_foreign + s.messages_lost_total


def flood_duration(n: int) -> float:
    """Simulated length [s] of a flooded run: long enough that the simulator (or controller)
    is still running when the last of ``n`` flooded messages arrives (a sample that arrives
    after the node exited is counted by nobody). 4 s per 2,500: floods of 50,000 took 2.5-5.5 s
    to publish here, a 4 s run at 6x real time lasts under a second, and with 4 s per 5,000 one
    of 5 floods of 50,000 was still arriving when the run ended (16,110 never taken)."""
    return 4.0 * max(1.0, n / 2500)


def control_flood_campaign(n: int = 5000, duration: float | None = None,
                           attempts: int = 3) -> dict:
    """``n`` controls at once into a lockstep run: rejected + reported lost = n, the states
    bit-identical to a clean run. The flood is sent once the campaign has seen the run 0.2 s
    old; a campaign starved of CPU may see that only after the run ended: such a flooded run
    is flown again (at most ``attempts`` in all). ``duration``: :func:`flood_duration`."""
    duration = flood_duration(n) if duration is None else duration
    clean = lockstep_run(duration, 0)
    for attempt in range(1, attempts + 1):
        dirty = lockstep_run(duration, 0, flood_controls=n)
        if dirty.get("flood during the run"):
            break
    rejected = sum(v for k, v in dirty["sim_controls"].items() if k != "accepted")
    a, b = clean["states"], dirty["states"]
    return {"sent": n, "publish seconds": dirty.get("flooded"), "sim rejected": rejected,
            "flooded runs": attempt,
            "flood during the run": bool(dirty.get("flood during the run")),
            "sim rejected foreign": dirty["sim_controls"].get("foreign", 0),
            "foreign controls lost (sequence gaps)": dirty.get("sim_lost"),
            "controller's controls lost (sequence gaps)": dirty.get("sim_gaps"),
            "accounted": rejected + (dirty.get("sim_lost") or 0),
            # every flooded control up to the last that arrived is rejected or counted lost;
            # the rest were still on the way when the run ended (nobody can count them)
            "numbered up to the last arrival": dirty.get("sim_numbered"),
            "not accounted": None if dirty.get("sim_numbered") is None else
            dirty["sim_numbered"] - dirty["sim_controls"].get("foreign", 0)
            - (dirty.get("sim_lost") or 0),
            "sim re-sent, repeated answers dropped": dirty.get("sim_resent"),
            "reached the plant": dirty["sim_controls"].get("accepted", -1)
            - clean["sim_controls"].get("accepted", 0),
            "states bit-identical": sorted(a) == sorted(b) and all(
                np.array_equal(a[t], b[t]) for t in a),
            "sim exit codes": (clean["sim_exit"], dirty["sim_exit"]),
            "sim hung": sum(bool(f.get("sim_hung")) for f in (clean, dirty))}


def measurement_flood_campaign(n: int = 5000, duration: float | None = None,
                               attempts: int = 3) -> dict:
    """``n`` measurements of a foreign sensor (numbered 1..n) at once into a lockstep run (the
    mirror image of :func:`control_flood_campaign`): the flood can push the simulator's
    measurement out of mpc_node's keep-last queue; the simulator then sends it again after
    ``resend_period`` and the run must go on bit-identical. Every foreign sample is rejected
    (``foreign``) or counted lost from the flooder's sequence gaps, up to the last one that
    arrived; ``not accounted`` is the rest of those (0). ``duration``: :func:`flood_duration`.

    The flood starts once the run is seen running (its clock at 10 Ts) and counts as during the
    run only if, while the simulator still runs, mpc_node's status accounts for every foreign
    sample or the run has gone on :data:`AFTER_FLOOD` instants since the flood was sent. A run that ended first is flown again, twice as long, up
    to ``attempts`` times (``flooded runs``, ``durations`` say so); the clean run is flown
    once, at the duration that held."""
    duration = flood_duration(n) if duration is None else duration
    durations = []
    for attempt in range(1, attempts + 1):
        durations.append(duration)
        dirty = lockstep_run(duration, 0, flood_measurements=n)
        if dirty.get("flood during the run"):
            break
        duration *= 2.0
    clean = lockstep_run(durations[-1], 0)
    a, b = clean["states"], dirty["states"]
    status = dirty.get("mpc_status", {})
    return {"sent": n, "publish seconds": dirty.get("flooded"), "flooded runs": attempt,
            "durations": durations,
            "flood during the run": bool(dirty.get("flood during the run")),
            "mpc rejected foreign": dirty["mpc_measurements"].get("foreign", 0),
            "mpc rejected foreign (last MpcStatus)": status.get("rejected_foreign"),
            "mpc messages lost": status.get("messages_lost_total"),
            "mpc foreign measurements lost (sequence gaps)": dirty.get("mpc_foreign_lost"),
            "numbered up to the last arrival": dirty.get("mpc_numbered"),
            "not accounted": None if dirty.get("mpc_numbered") is None else
            dirty["mpc_numbered"] - dirty["mpc_measurements"].get("foreign", 0)
            - (dirty.get("mpc_foreign_lost") or 0),
            "sim re-sent, repeated answers dropped": dirty.get("sim_resent"),
            "mpc answered again": dirty.get("mpc_repeats"),
            "reached the estimator": dirty["mpc_measurements"].get("accepted", -1)
            - clean["mpc_measurements"].get("accepted", 0),
            "states bit-identical": sorted(a) == sorted(b) and all(
                np.array_equal(a[t], b[t]) for t in a),
            "sim exit codes": (clean["sim_exit"], dirty["sim_exit"]),
            "mpc exit codes": (clean["exit_code"], dirty["exit_code"]),
            "mpc alive": dirty.get("mpc_alive"),
            "sim hung": sum(bool(f.get("sim_hung")) for f in (clean, dirty))}


def flood_campaign(n: int = 5000) -> dict:
    """``n`` measurements to a lockstep mpc_node as fast as possible: answered + lost = n."""
    fig = {"sent": n, "answered": 0, "lost (MpcStatus)": 0, "alive": False}
    # stamp_tolerance: a gap of thousands of lost samples must not look like a future stamp
    with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep", "-p", "stamp_tolerance:=1000.0",
                           "-p", "publish_predicted_path:=false"]) as proc, \
            ros_context() as ctx:
        client = FaultInjector(ctx, "flooder")
        try:
            assert client.wait_for_mpc_node(), proc.output()
            stamp = client.handshake(0)
            base = len(client.controls)
            # answers counted by their sequence numbers (1, 2, ... per run token), not by what
            # this client received: a starved client's own queue may drop some of them
            seq0 = client.controls[-1][1].sequence if base else 0

            def answered() -> int:
                return client.controls[-1][1].sequence - seq0 if len(client.controls) > base \
                    else 0
            started = time.monotonic()
            for k in range(n):
                client.measurement(stamp + k * TS_NS)
            fig["publish seconds"] = time.monotonic() - started

            def settled() -> bool:
                if not client.statuses:
                    return False
                lost = client.statuses[-1][1].messages_lost_total
                return answered() + lost >= n
            # the keep-all queue holds the whole flood: each is answered with a solve, which
            # on a loaded machine takes minutes for 5,000
            client.spin_until(settled, 600.0)
            last_len = -1
            while last_len != len(client.controls):     # until the answers stop coming
                last_len = len(client.controls)
                client.spin_for(3.0)
            fig["answered"] = answered()
            fig["answers this client missed"] = answered() - (len(client.controls) - base)
            fig["lost (MpcStatus)"] = int(client.statuses[-1][1].messages_lost_total)
            fig["accounted"] = fig["answered"] + fig["lost (MpcStatus)"]
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    fig["lost logged"] = "never arrived" in fig["log_tail"]
    return fig


def reference_flood_campaign(n: int = 5000) -> dict:
    """``n`` revisions of one reference (same stamp, revisions 1..n) as fast as one publisher
    can send them to a lockstep ``mpc_node`` that holds revision 0: the latched depth-1 queue
    keeps only the newest, and every revision is either taken or counted lost (a skipped
    revision of the same stamp: ``messages_lost_total``); the node stays alive, holds the
    last revision, and still answers."""
    fig = {"sent": n, "alive": False}
    with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep",
                           "-p", "publish_predicted_path:=false"]) as proc, \
            ros_context() as ctx:
        client = FaultInjector(ctx, "reference_flooder")
        try:
            assert client.wait_for_mpc_node(), proc.output()
            stamp_ns = 1_000_000_000
            msg = hover_reference(stamp_ns)
            client.pub_ref.publish(msg)
            assert wait_for_output(proc, "revision 0 received", 30.0), proc.output()
            started = time.monotonic()
            for k in range(1, n + 1):
                msg.revision = k
                client.pub_ref.publish(msg)
            fig["publish seconds"] = time.monotonic() - started
            fig["last revision taken"] = wait_for_output(proc, f"revision {n} received", 120.0)
            client.handshake(0)        # an answer carries the totals (MpcStatus)
            status = client.statuses[-1][1] if client.statuses else None
            fig["lost (MpcStatus)"] = None if status is None else int(
                status.messages_lost_total)
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    refs = _count(fig["log_tail"], "reference revisions:")
    fig["taken"] = refs.get("accepted", 0) - 1          # revision 0 before the flood
    fig["rejected"] = sum(v for k, v in refs.items() if k != "accepted")
    fig["accounted"] = fig["taken"] + fig["rejected"] + (fig["lost (MpcStatus)"] or 0)
    return fig
