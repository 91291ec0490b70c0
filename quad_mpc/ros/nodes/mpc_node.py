"""``mpc_node``: Kalman estimator + linear MPC (OSQP) on the ROS graph.

Holds one :class:`quad_mpc.pipeline.ControlPipeline` (the same object the in-process loop
uses). Subscribes to ``/quad/measurement`` (or ``/quad/state`` with
``estimator_mode: passthrough``) and ``/quad/reference``; publishes ``/quad/control`` (stamped
with the measurement it answers, valid until the next control instant), ``/quad/mpc/status``
every step and ``/quad/mpc/predicted_path`` (ENU).

Modes (``mode``, read-only):

lockstep (default)
    Every measurement is answered at once with the control for its stamp. With
    ``wait_for_reference`` the answer to a measurement that arrives before any reference is
    deferred until the reference arrives (at most ``reference_wait_timeout`` wall seconds),
    which makes a run's first steps deterministic. Solves are bounded by ``mpc.max_iter``
    only (no wall-clock ``mpc.time_limit``), so results do not depend on machine load.
realtime
    A timer at 1/Ts (node clock) controls from the latest measurement. Safe behaviours: a
    measurement older than ``state_timeout`` -> level attitude with hover thrust
    (MODE_STALE_STATE); the reference ending more than ``reference_timeout`` ago -> hold
    position at the last good
    estimate (MODE_STALE_REFERENCE). Normal control resumes with fresh data. With
    ``measurement_deadline`` > 0 the measurement subscription requests that QoS deadline and a
    miss (or the measurement's last publisher leaving the graph) switches to MODE_STALE_STATE at
    once, without waiting for ``state_timeout``; the publisher must offer a deadline at most
    as long (sim_node ``measurement_deadline``), or DDS does not match them.

Time integrity (:mod:`quad_mpc.stamps`): every well-formed measurement (or state) is checked
before it reaches the estimator. Rejected, counted per cause in ``MpcStatus`` and the stop
summary, logged (throttled, <= 1 KB) and not answered: a stamp that is negative or so large that
the answer's stamps (up to stamp + (N + 1) Ts) overflow int32 seconds; a duplicate of, or older
than, the last accepted stamp; more than ``stamp_tolerance`` past the previous accepted stamp
(lockstep) or past the node clock (realtime, or with ``use_sim_time``); realtime: older than the
node clock minus ``state_timeout``. References are ordered by (``header.stamp``, ``revision``):
one that is not later than the last accepted is a duplicate or out of order; their stamps must be
representable and, where the node clock relates to them, not in the future.
Measurements missing from the Ts grid of accepted stamps, foreign senders' measurements missing
from their sequence numbers, and skipped reference revisions (superseded in the depth-1 latched
queue) are counted in ``messages_lost_total`` and logged (QoS message-lost events are not armed:
see ``QuadNode.watch``). A measurement of the paired simulator with the stamp and sequence
number of the last one taken is a lockstep re-send (sim_node ``resend_period``): it is answered
with the same command again (bytes and sequence number unchanged) and not estimated again.

Pairing (:class:`quad_mpc.stamps.Pairing`): the node confirms the run token announced in
``/quad/run_config`` and from then on takes measurements (states) only with that token; any
other (another simulator, a replayed earlier run, a source that sets none) is rejected before the
estimator, counted (``MpcStatus.rejected_foreign``) and logged. A later run configuration with
another token is ignored. Until a run is announced the node takes any token (third-party
sources, ``replay --regression``). Every command carries the confirmed token (0 before) and a
sequence number (1, 2, ... per token), from which the simulator counts lost commands. The input
subscription stays keep-last (``qos.DATA``): a flood overflowing it drops the oldest samples and
the newest arrive, so the Ts grid shows every loss (a full keep-all queue drops the newest: the
tail of a flood vanished uncounted, docs/reliability.md); a flood that pushes the simulator's
measurement out is answered by its re-send.

Safety in both modes: a malformed or non-finite measurement is rejected with a logged reason
and answered with the safe command (MODE_INVALID_INPUT); a bad reference is rejected and the
previous one kept; every published command is finite and inside the input bounds; on
SIGINT/SIGTERM a final safe command (hover thrust, frame_id ``safe_stop``) is published.
Parameter changes to ``mpc.*``/``estimator.*`` rebuild the pipeline (it re-initializes from the
next measurement) or are refused with the reason, leaving the running configuration unchanged.
"""

from __future__ import annotations

import json
import math
import sys
import time
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from nav_msgs.msg import Path
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import String

from quad_mpc.config.base import build
from quad_mpc.ros import conversions as cv
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.estimator import EstimatorConfig
from quad_mpc.mpc import MpcConfig
from quad_mpc.modes import ControlMode, mode_of
from quad_mpc.mpc import MpcStatus as CoreStatus
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.ros.qos import DATA, LATCHED, with_deadline
from quad_mpc.stamps import (MAX_REVISION_KEY, Cause, Pairing, SenderGaps, StampGuard, clip,
                             representable, revision_key)
from quad_mpc.topics import NAMES as TOPICS   # relative: resolved in the node's namespace
from quad_sim.errors import ConfigError, QuadError
from quad_sim.params import VehicleParams


class ShiftedReference:
    """A reference whose trajectory time zero is at ROS time ``offset`` [s]."""

    def __init__(self, traj, offset: float) -> None:
        self.traj, self.offset = traj, offset

    def sample_many(self, times):
        return self.traj.sample_many(np.asarray(times, dtype=float) - self.offset)


class MpcNode(QuadNode):
    """Thin ROS wrapper around :class:`ControlPipeline`."""

    def __init__(self) -> None:
        super().__init__("mpc_node")
        cfg = self.declare_schema()
        self.mode, self.est_mode = cfg.mode, cfg.estimator_mode
        self.measured = cfg.measured_indices
        self.wait_for_reference = cfg.wait_for_reference
        self.start_without_reference = cfg.start_without_reference
        self.ref_wait = cfg.reference_wait_timeout
        self.state_timeout, self.ref_timeout = cfg.state_timeout, cfg.reference_timeout
        deadline = cfg.measurement_deadline
        self.publish_path = cfg.publish_predicted_path
        self.path_period_ns = cv.seconds_to_ns(cfg.predicted_path_period)
        self.last_path_ns = None
        self.vehicle = build(VehicleParams, cfg.vehicle)
        self.pipeline = self._build(cfg)
        self.ts_ns = cv.seconds_to_ns(self.pipeline.mpc_config.Ts)
        self.lower, self.upper = self.vehicle.input_bounds()
        self.lower_list, self.upper_list = self.lower.tolist(), self.upper.tolist()
        self.safe_u = np.array([self.vehicle.hover_thrust, 0.0, 0.0, 0.0])
        self.add_on_set_parameters_callback(self._on_set_parameters)
        tolerance = cv.seconds_to_ns(cfg.stamp_tolerance)

        self.reference = None
        self.reference_end = math.inf      # ROS time [s] of the reference's last sample
        self.pending = None                # deferred (stamp_ns, y, wall) while waiting
        self.latest = None                 # realtime: (stamp_ns, y, wall_received)
        self.last_stamp = None
        self.stale_since = -math.inf       # realtime: deadline miss / source lost (monotonic)
        self.counters = {"solver_failures": 0, "fallbacks": 0, "rejected": 0}
        horizon_ns = (self.pipeline.mpc_config.N + 1) * self.ts_ns
        realtime = self.mode == "realtime"
        self.meas_guard = StampGuard(
            tolerance, max_age_ns=cv.seconds_to_ns(self.state_timeout) if realtime else None,
            step_limit_ns=None if realtime else tolerance, margin_ns=horizon_ns,
            grid_ns=self.ts_ns)
        # ordered by (stamp, revision); the range and clock rules apply to the stamps
        self.ref_guard = StampGuard(tolerance, max_ns=MAX_REVISION_KEY)
        self.revisions_skipped = 0   # superseded in the depth-1 latched queue before arrival
        self._totals_key: tuple | None = None
        self._totals_value: dict = {}
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_relates = realtime or self.use_sim_time

        self.run_config = None
        self.confirmed = False
        self.pairing = Pairing()      # any token until a run is confirmed
        self.sequence = 0             # commands published with the current token
        self.meas_gaps = SenderGaps()  # measurements lost, per sender (sequence gaps)
        self.meas_seen = (None, 0)    # (stamp, sequence) of the partner's last measurement
        self.last_command = (None, b"")   # (stamp answered, CDR bytes) of the last command
        self.repeats = 0              # re-sent measurements (lockstep) answered again
        self.pub_ready = self.create_publisher(String, TOPICS["controller"], LATCHED)
        self.pub_u = self.create_publisher(ControlInput, TOPICS["control"], DATA)
        self.pub_status = self.create_publisher(MpcStatus, TOPICS["status"], DATA)
        self.pub_path = self.create_publisher(Path, TOPICS["predicted_path"], DATA)
        from quad_mpc.ros.health import ControllerHealth, Window   # /diagnostics
        self.solve_times = Window()
        self.diagnose("controller", ControllerHealth(self, self.solve_times))
        from quad_mpc.ros.markers import NS_PREDICTED, PREDICTED_PERIOD, PathMarkers
        self.pub_markers = PathMarkers(self, NS_PREDICTED, PREDICTED_PERIOD)   # prediction
        sensor_qos = with_deadline(DATA, deadline if self.mode == "realtime" else 0.0)
        topic = TOPICS["state" if self.est_mode == "passthrough" else "measurement"]
        events = self.watch(topic, self._on_measurement_source_lost, self._on_deadline_missed)
        if self.est_mode == "passthrough":
            self.create_subscription(QuadState, topic, self._on_state, sensor_qos,
                                     event_callbacks=events)
        else:
            # Raw: the fields come straight from the bytes (quad_mpc.ros.cdr).
            self.create_subscription(Measurement, topic, self._on_measurement, sensor_qos,
                                     raw=True, event_callbacks=events)
        self.create_subscription(ReferenceTrajectory, TOPICS["reference"], self._on_reference,
                                 LATCHED, event_callbacks=self.watch(
                                     TOPICS["reference"], self._on_reference_source_lost))
        # Last: the announced configuration may arrive at once (latched) and is checked
        # against everything above.
        self.create_subscription(String, TOPICS["run_config"], self._on_run_config, LATCHED)
        if self.mode == "realtime":
            self.create_timer(self.pipeline.mpc_config.Ts, self._on_timer)
        # Wall time: the reference wait must expire even while /clock stands still.
        self.create_timer(0.02, self._check_pending,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        cfg = self.pipeline.mpc_config
        self.get_logger().info(f"mpc_node ready: {self.mode}, Ts={cfg.Ts} s, N={cfg.N}, "
                               f"M={cfg.M}, estimator={self.est_mode}/"
                               f"{self.pipeline.disturbance_model}")

    # ------------------------------------------------------------------ configuration
    def _build(self, cfg) -> ControlPipeline:
        return ControlPipeline(self.vehicle, build(MpcConfig, cfg.mpc),
                               build(EstimatorConfig, cfg.estimator),
                               tuple(range(12)) if self.est_mode == "passthrough"
                               else self.measured, self.est_mode,
                               deterministic=self.mode == "lockstep")

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        if not any(n.startswith(("mpc.", "estimator.")) for n in changes):
            try:
                self.schema_values(changes)
            except QuadError as exc:
                return self.refuse(str(exc))
            return SetParametersResult(successful=True)
        try:
            pipeline = self._build(self.schema_values(changes))
        except (QuadError, ValueError, TypeError) as exc:
            return self.refuse(str(exc))
        self.pipeline = pipeline
        self.get_logger().info("controller rebuilt with the new parameters")
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ start handshake
    def _on_run_config(self, msg: String) -> None:
        """The simulator's announced configuration: agree (and confirm it once a reference
        is held), or refuse the run with one clear error naming both values."""
        try:
            run = json.loads(msg.data)
            ts, vehicle = float(run["control_period"]), dict(run["vehicle"])
            token = int(run.get("run_token", 0))
        except (ValueError, KeyError, TypeError) as exc:
            self._reject("run configuration", exc)
            return
        if self.confirmed:
            if token != self.pairing.token:
                self.get_logger().warning(clip(
                    f"ignored the run configuration of another run (token {token}; paired "
                    f"with {self.pairing.token})"), throttle_duration_sec=1.0)
            return
        mine = self.pipeline.mpc_config.Ts
        problems = []
        if cv.seconds_to_ns(ts) != self.ts_ns:
            problems.append(f"control period: simulator {ts} s, controller mpc.Ts {mine} s")
        own = self.vehicle.to_dict()
        for key in own:
            if key in vehicle and vehicle[key] != own[key]:
                problems.append(f"vehicle.{key}: simulator {vehicle[key]}, controller "
                                f"{own[key]}")
        if problems:
            self.get_logger().error(
                "configuration mismatch with the simulator, refusing the run: "
                + "; ".join(problems) + " (set the same values on both nodes, e.g. with one "
                "--params-file; a deliberate model mismatch is plant.mismatch on sim_node)")
            self.exit_code = 2
            self.finished = True
            return
        if run.get("mismatch"):
            self.get_logger().warning(f"the simulator runs a deliberate model mismatch "
                                      f"(plant.mismatch {run['mismatch']}): the true vehicle "
                                      "differs from this controller's model")
        self.run_config = run
        self._confirm()

    def _confirm(self) -> None:
        if self.confirmed or self.run_config is None:
            return
        if self.reference is None and not self.start_without_reference:
            return   # confirmed once the reference arrives: the run starts on it
        if self.pub_u.get_subscription_count() < int(self.run_config.get("control_readers", 0)):
            return   # a reader of the commands (a recorder) not matched yet: retried (timer)
        token = int(self.run_config.get("run_token", 0))
        self.pairing.pair(token)
        self.sequence = 0
        self._publish_confirmation()
        self.confirmed = True
        self.get_logger().info("configuration agreed with the simulator; ready")

    def _publish_confirmation(self) -> None:
        """The confirmation of the announced configuration, for this run's token."""
        msg = String()
        msg.data = json.dumps({"node": self.get_fully_qualified_name(),
                               "control_period": self.pipeline.mpc_config.Ts,
                               "run_token": self.pairing.token})
        self.pub_ready.publish(msg)

    # ------------------------------------------------------------------ inputs
    def _reject(self, what: str, exc: Exception) -> None:
        self.counters["rejected"] += 1
        if not self.quiet(f"{what} rejected"):
            self.get_logger().warning(clip(f"{what} rejected ({self.counters['rejected']} so "
                                           f"far): {exc}"))

    def _now(self) -> int | None:
        """The node clock [ns] if it relates to the stamps (realtime, use_sim_time), else None.

        On sim time the clock reads 0 until the first /clock arrives; before that (or in a rig
        that publishes none, e.g. ``replay --regression``) it says nothing about the stamps.
        """
        if not self.clock_relates:
            return None
        now = self.get_clock().now().nanoseconds
        return None if now == 0 and self.use_sim_time else now

    def _reference_stamp_ok(self, msg: ReferenceTrajectory) -> bool:
        stamp, start = cv.time_to_ns(msg.header.stamp), cv.time_to_ns(msg.start_time)
        now = self._now()
        if not (representable(stamp) and representable(start)):
            cause = self.ref_guard.reject(Cause.OUT_OF_RANGE)
        elif now is not None and stamp > now + self.ref_guard.tolerance_ns:
            cause = self.ref_guard.reject(Cause.FUTURE)
        else:
            last = self.ref_guard.last_ns
            key = revision_key(stamp, msg.revision)
            if not self.stamp_ok(self.ref_guard, f"reference (stamp, revision) "
                                 f"({stamp} ns, {msg.revision}) as key", key):
                return False
            if last is not None and last >> 32 == stamp and key - last > 1:
                self.revisions_skipped += key - last - 1
            return True
        self.get_logger().warning(f"reference stamped {stamp} ns (start {start} ns) rejected: "
                                  f"{cause.value}", throttle_duration_sec=1.0)
        return False

    def _on_reference(self, msg: ReferenceTrajectory) -> None:
        try:
            traj, start_ns = cv.msg_to_reference(msg)
        except (QuadError, ValueError) as exc:
            self._reject("reference", exc)
            return
        if not self._reference_stamp_ok(msg):
            return
        offset = start_ns * 1e-9
        self.reference = traj if start_ns == 0 else ShiftedReference(traj, offset)
        self.reference_end = offset + traj.t0 + traj.dt * (len(traj.positions) - 1)
        self.get_logger().info(f"reference '{msg.name}' revision {msg.revision} received "
                               f"({len(traj.positions)} samples)")
        self._confirm()
        self._check_pending()

    def _on_measurement(self, data: bytes) -> None:
        try:
            msg = cv.measurement_from_cdr(data)
        except ConfigError as exc:
            self._reject("measurement", exc)   # no stamp to answer
            return
        stamp, partner = msg.stamp_ns, not self.pairing.foreign(msg.run_token)
        if partner and msg.sequence and (stamp, msg.sequence) == self.meas_seen:
            self._answer_again(stamp)
            return
        lost = self.meas_gaps.observe(msg.run_token, msg.sequence, partner)
        if lost and not partner and not self.quiet("foreign measurements lost"):
            self.get_logger().warning(
                f"{lost} measurement(s) of a foreign sender (token {msg.run_token}) before "
                f"number {msg.sequence} never arrived ({self.meas_gaps.foreign_missing} of "
                "foreign senders so far)")
        if not self.paired_ok(self.meas_guard, self.pairing, "measurement", msg.run_token,
                              msg.stamp):
            return
        self.meas_seen = (stamp, msg.sequence)
        try:
            _, y = cv.measurement_values(msg, expected=self.measured)
        except (QuadError, ValueError) as exc:
            self._reject("measurement", exc)
            if self.mode == "lockstep" and representable(stamp + self.meas_guard.margin_ns):
                self._publish_safe(stamp, ControlMode.INVALID_INPUT)
            return
        missing = self.meas_guard.missing
        if self.stamp_ok(self.meas_guard, "measurement", stamp, self._now()):
            if self.meas_guard.missing > missing and not self.quiet("measurements lost"):
                self.get_logger().warning(
                    f"{self.meas_guard.missing - missing} measurement(s) before t="
                    f"{stamp * 1e-9:.3f} s never arrived ({self.meas_guard.missing} so far)")
            self._accept(stamp, y)

    def _answer_again(self, stamp: int) -> None:
        """A lockstep simulator re-sent the measurement stamped ``stamp`` (it has waited
        ``resend_period`` for the answer): the same command again, bytes and sequence number
        unchanged, so the estimator and the plan see it once. Not answered yet (waiting for
        the reference): the pending answer will be."""
        self.repeats += 1
        answered, data = self.last_command
        if answered == stamp:
            self.pub_u.publish(data)
        self.get_logger().info(f"measurement t={stamp * 1e-9:.3f} s received again "
                               f"({'answered again' if answered == stamp else 'not answered yet'}"
                               f"; {self.repeats} so far)", throttle_duration_sec=1.0)

    def _on_state(self, msg: QuadState) -> None:
        if not self.paired_ok(self.meas_guard, self.pairing, "state", msg.run_token,
                              msg.header.stamp):
            return
        stamp = cv.time_to_ns(msg.header.stamp)
        if stamp % self.ts_ns:
            return   # passthrough: only the control instants of the fine state grid
        try:
            y = cv.msg_to_state(msg)
        except (QuadError, ValueError) as exc:
            self._reject("state", exc)
            if self.mode == "lockstep" and representable(stamp + self.meas_guard.margin_ns):
                self._publish_safe(stamp, ControlMode.INVALID_INPUT)
            return
        if self.stamp_ok(self.meas_guard, "state", stamp, self._now()):
            self._accept(stamp, y)

    def _accept(self, stamp: int, y: np.ndarray) -> None:
        if self.mode == "realtime":
            self.latest = (stamp, y, time.monotonic())
            return
        if self.reference is None and self.wait_for_reference:
            self.pending = (stamp, y, time.monotonic())
            return
        self._control(stamp, y, self.reference)

    def _check_pending(self) -> None:
        self._confirm()
        if self.pending is None:
            return
        stamp, y, since = self.pending
        if self.reference is not None or time.monotonic() - since > self.ref_wait:
            if self.reference is None:
                self.get_logger().warning("no reference within reference_wait_timeout: "
                                          "hovering")
            self.pending = None
            self._control(stamp, y, self.reference)

    def _on_measurement_source_lost(self) -> None:
        if self.mode == "lockstep":   # the normal end of a run: the simulator finished
            self.get_logger().info("measurement source gone: no publisher left on the "
                                   "measurement topic")
            return
        self.get_logger().warning("measurement source lost: no publisher left on the "
                                  "measurement topic")
        self._mark_stale()

    def _on_deadline_missed(self) -> None:
        if not self.quiet("deadline"):
            self.get_logger().warning("measurement deadline missed")
        self._mark_stale()

    def _mark_stale(self) -> None:
        """Realtime: treat the latest measurement as stale now (until a fresh one arrives)."""
        if self.mode != "realtime" or self.latest is None:
            return
        already = self.latest[2] <= self.stale_since
        self.stale_since = time.monotonic()
        if not already:   # the safe command now; the timer repeats it until fresh data
            self._on_timer()

    def _on_reference_source_lost(self) -> None:
        self.get_logger().info("reference publisher gone: the last reference stays in use "
                               "(reference_timeout applies past its end)")

    def _on_timer(self) -> None:
        if self.latest is None:
            return
        stamp, y, received = self.latest
        now_ns = self.get_clock().now().nanoseconds
        if (received <= self.stale_since
                or time.monotonic() - received > self.state_timeout):
            self._publish_safe(max(stamp, now_ns), ControlMode.STALE_STATE)
            return
        ref = self.reference
        stale_ref = ref is not None and now_ns * 1e-9 > self.reference_end + self.ref_timeout
        self._control(stamp, y, None if stale_ref else ref,
                      ControlMode.STALE_REFERENCE if stale_ref else None)

    # ------------------------------------------------------------------ outputs
    def _control(self, stamp: int, y: np.ndarray, reference, mode_override=None) -> None:
        started = time.perf_counter()
        try:
            out = self.pipeline.step(stamp * 1e-9, y, reference)
        except (QuadError, ValueError, ArithmeticError) as exc:
            self._reject("controller step", exc)
            self._publish_safe(stamp, ControlMode.INVALID_INPUT)
            return
        res = out.result
        self.solve_times.add(res.solve_time)
        u = res.u
        # Last line of defence (the core already clips): a NaN fails the comparisons too.
        if not all(lo <= v <= hi for v, lo, hi in zip(u.tolist(), self.lower_list,
                                                       self.upper_list)):
            u = np.clip(np.nan_to_num(res.u, nan=0.0), self.lower, self.upper)
            self.pipeline.applied(u)
        self.last_stamp = stamp
        self.pub_u.publish(self._command(u, stamp))
        mode = mode_of(res.status)
        if mode_override is not None:
            mode = mode_override
        failed = res.status in (CoreStatus.SHIFTED_PLAN, CoreStatus.FALLBACK_LQR)
        self.counters["solver_failures"] += int(failed)
        self.counters["fallbacks"] += int(bool(res.fallback))
        if failed and not self.quiet("solver"):
            self.get_logger().warning(f"solver: {res.solver_status} -> {mode.text} "
                                      f"({self.counters['solver_failures']} failures so far)")
        self._publish_status(stamp, mode, res, out, time.perf_counter() - started)
        if self.publish_path and (self.last_path_ns is None or stamp < self.last_path_ns
                                  or stamp - self.last_path_ns >= self.path_period_ns):
            self.last_path_ns = stamp
            pred = np.asarray(res.predicted_states)
            stamps = [stamp + i * self.ts_ns for i in range(len(pred))]
            self.pub_path.publish(cv.path_enu_cdr(pred[:, 0:3], pred[:, 8], stamps, stamp))
            self.pub_markers.publish_path(pred[:, 0:3], stamp)

    def _publish_status(self, stamp, mode, res, out, step_time) -> None:
        self.pub_status.publish(cv.status_to_cdr(
            stamp, mode=int(mode), mode_text=mode.text, solver_status=res.solver_status,
            iterations=int(res.iterations), solve_time=float(res.solve_time),
            step_time=float(step_time), cost=float(res.cost) if math.isfinite(res.cost) else 0.0,
            fallback=bool(res.fallback), clipped=bool(res.clipped),
            disturbance_estimate=out.d_hat, disturbance_model=out.disturbance_model,
            predicted_length=len(res.predicted_states), **self._totals()))

    def _totals(self) -> dict:
        """The running totals of MpcStatus (recomputed only when a count changed)."""
        key = (self.meas_guard.rejected, self.ref_guard.rejected, self.meas_guard.missing,
               self.revisions_skipped, self.meas_gaps.foreign_missing, *self.counters.values())
        if key != self._totals_key:
            self._totals_key, self._totals_value = key, self._count_totals()
        return self._totals_value

    def _count_totals(self) -> dict:
        by_cause = {c.value: self.meas_guard.counts[c.value] + self.ref_guard.counts[c.value]
                    for c in Cause if c is not Cause.NOT_AWAITED}
        return {"solver_failures_total": self.counters["solver_failures"],
                "fallbacks_total": self.counters["fallbacks"],
                "rejected_inputs_total": self.counters["rejected"],
                "stamp_rejections_total": sum(by_cause.values()),
                **{f"rejected_{k}": v for k, v in by_cause.items()},
                "messages_lost_total": self._lost()}

    def _lost(self) -> int:
        """Samples lost on the way: measurements missing from the Ts grid of accepted stamps,
        foreign senders' measurements missing from their sequence numbers, and skipped
        reference revisions (QoS message-lost events are not armed: ``QuadNode.watch``)."""
        return self.meas_guard.missing + self.meas_gaps.foreign_missing + self.revisions_skipped

    def _command(self, u: np.ndarray, stamp: int, frame_id: str = "base_frd") -> bytes:
        """The command answering ``stamp`` (CDR bytes): the run's token, the next sequence
        number."""
        self.sequence += 1
        data = cv.control_to_cdr(u, stamp, stamp + self.ts_ns, self.pairing.token,
                                 self.sequence, frame_id)
        self.last_command = (stamp, data)
        return data

    def _publish_safe(self, stamp: int, mode: int, frame_id: str = "base_frd") -> None:
        """Level attitude, hover thrust: the documented safe command (and its status)."""
        self.pub_u.publish(self._command(self.safe_u, stamp, frame_id))
        self.pipeline.applied(self.safe_u)
        if frame_id == SAFE_STOP_FRAME:
            return   # shutting down: the command is marked, no step status
        self.counters["fallbacks"] += 1
        self.pub_status.publish(cv.status_to_cdr(
            stamp, mode=int(mode), mode_text=mode.text, fallback=True,
            disturbance_model=self.pipeline.disturbance_model, **self._totals()))

    def on_stop(self) -> None:
        stamp = self.last_stamp + self.ts_ns if self.last_stamp is not None else 0
        self._publish_safe(stamp, ControlMode.STALE_STATE, frame_id=SAFE_STOP_FRAME)
        self.pub_u.wait_for_all_acked(Duration(seconds=1.0))
        self.get_logger().info(f"stopped after publishing a final safe command; "
                               f"totals: {self.counters}; measurement stamps: "
                               f"{self.meas_guard.summary()}; reference revisions: "
                               f"{self.ref_guard.summary()}; messages lost: "
                               f"{self._lost()} ({self.meas_gaps.foreign_missing} of foreign "
                               f"measurement senders); re-sent measurements answered again: "
                               f"{self.repeats}; foreign measurement numbers up to "
                               f"{self.meas_gaps.foreign_numbered}")


def main(args=None) -> int:
    return main_for(MpcNode, args)


if __name__ == "__main__":
    sys.exit(main())
