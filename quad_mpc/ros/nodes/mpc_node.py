"""``mpc_node``: the controller (default: Kalman estimator + linear MPC) on the ROS graph.

Holds one guarded controller plugin (:mod:`quad_mpc.controllers`; ``-p controller:=<name>``,
its settings the parameters ``<name>.*``), the same object the in-process loop uses. A
controller fault (it raises, returns a malformed command, or in realtime mode takes longer
than ``mpc.Ts``) is answered with the safe command (mode ``invalid_input``, solver status
``controller fault: ...``), counted in ``solver_failures_total`` and logged at most once per
second; an unknown controller, or one that fails to load, flies only such answers.
Subscribes to ``/quad/measurement`` (or ``/quad/state`` with ``estimator_mode: passthrough``)
and ``/quad/reference``; publishes ``/quad/control`` (stamped with the measurement it answers,
valid until the next control instant), ``/quad/mpc/status`` every step and
``/quad/mpc/predicted_path`` (ENU).
Its supervision (:class:`quad_mpc.supervision.Supervisor`: the stamp rules, stale data, the
safe command, the reference wait) and the controller side of the lockstep protocol
(:class:`quad_mpc.lockstep.ControllerSide`, specified in docs/protocol.md) are core objects too.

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
Parameter changes to ``mpc.*``/``estimator.*``/``<controller>.*`` rebuild the controller (it
re-initializes from the next measurement) or are refused with the reason, leaving the running
configuration unchanged.
"""

from __future__ import annotations

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from nav_msgs.msg import Path
from quad_msgs.msg import ControlInput, Measurement, MpcStatus, QuadState, ReferenceTrajectory
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import String

from quad_sim.config.base import build
from quad_mpc.controllers import GuardedController, SafeController
from quad_mpc.controllers.params import build_controller, node_spec
from quad_mpc.controllers.registry import DEFAULT as CONTROLLER_DEFAULT
from quad_mpc.ros import conversions as cv
from quad_mpc.lockstep import ControllerSide
from quad_mpc.mpc import MpcConfig
from quad_mpc.modes import ControlMode
from quad_mpc.ros.health import ControllerHealth, Window   # /diagnostics
from quad_mpc.ros.markers import NS_PREDICTED, PREDICTED_PERIOD, PathMarkers
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.responder import Reply, Responder
from quad_mpc.ros.qos import DATA, LATCHED, with_deadline
from quad_mpc.stamps import Cause, clip, revision_key
from quad_mpc.supervision import Answer, Supervisor
from quad_mpc.topics import NAMES as TOPICS   # relative: resolved in the node's namespace
from quad_sim.errors import ConfigError, QuadError
from quad_sim.params import VehicleParams


class MpcNode(QuadNode):
    """Maps topics and timers onto the guarded controller, its
    :class:`~quad_mpc.supervision.Supervisor`, the protocol's
    :class:`~quad_mpc.lockstep.ControllerSide` and the :class:`~quad_mpc.responder.Responder`
    that turns their answers into replies."""

    def __init__(self, **kwargs) -> None:
        super().__init__("mpc_node", **kwargs)
        chosen = self._parameter_overrides.get("controller")
        cfg = self.declare_schema(spec=node_spec(chosen.value if chosen is not None
                                                 else CONTROLLER_DEFAULT))
        self.mode, self.est_mode = cfg.mode, cfg.estimator_mode
        self.measured = cfg.measured_indices
        self.start_without_reference = cfg.start_without_reference
        self.ref_wait = cfg.reference_wait_timeout
        deadline = cfg.measurement_deadline
        self.vehicle = build(VehicleParams, cfg.vehicle)
        controller = self._build(cfg)
        self.ts_ns = cv.seconds_to_ns(self.mpc_config.Ts)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        realtime = self.mode == "realtime"
        self.supervisor = Supervisor(
            self.vehicle, self.ts_ns, self.mpc_config.N, realtime=realtime,
            wait_for_reference=cfg.wait_for_reference, state_timeout=cfg.state_timeout,
            reference_timeout=cfg.reference_timeout,
            stamp_tolerance_ns=cv.seconds_to_ns(cfg.stamp_tolerance))
        self.meas_guard = self.supervisor.measurements
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_relates = realtime or self.use_sim_time

        # The lockstep protocol's controller side: pairing, numbering, the re-send answer.
        self.protocol = ControllerSide(self.mpc_config.Ts, self.vehicle.to_dict())
        self.responder = Responder(controller, self.supervisor, self.protocol,
                                   publish_path=cfg.publish_predicted_path,
                                   path_period_ns=cv.seconds_to_ns(cfg.predicted_path_period))
        self.pub_ready = self.create_publisher(String, TOPICS["controller"], LATCHED)
        self.pub_u = self.create_publisher(ControlInput, TOPICS["control"], DATA)
        self.pub_status = self.create_publisher(MpcStatus, TOPICS["status"], DATA)
        self.pub_path = self.create_publisher(Path, TOPICS["predicted_path"], DATA)
        self.solve_times = Window()
        self.diagnose("controller", ControllerHealth(self, self.solve_times))   # /diagnostics
        self.pub_markers = PathMarkers(self, NS_PREDICTED, PREDICTED_PERIOD)   # prediction
        sensor_qos = with_deadline(DATA, deadline if realtime else 0.0)
        topic = TOPICS["state" if self.est_mode == "passthrough" else "measurement"]
        events = self.watch(topic, self._on_measurement_source_lost, self._on_deadline_missed)
        if self.est_mode == "passthrough":
            self.create_subscription(QuadState, topic, self._on_state, sensor_qos,
                                     event_callbacks=events)
        else:
            # Raw: the fields come straight from the bytes (quad_mpc.cdr).
            self.create_subscription(Measurement, topic, self._on_measurement, sensor_qos,
                                     raw=True, event_callbacks=events)
        self.create_subscription(ReferenceTrajectory, TOPICS["reference"], self._on_reference,
                                 LATCHED, event_callbacks=self.watch(
                                     TOPICS["reference"], self._on_reference_source_lost))
        # Last: the announced configuration may arrive at once (latched) and is checked
        # against everything above.
        self.create_subscription(String, TOPICS["run_config"], self._on_run_config, LATCHED)
        if realtime:
            self.create_timer(self.mpc_config.Ts, self._on_timer)
        # Wall time: the reference wait must expire even while /clock stands still.
        self.create_timer(0.02, self._check_pending,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        cfg_name, cfg = self.get_parameter("controller").value, self.mpc_config
        self.get_logger().info(f"mpc_node ready: {self.mode}, controller {cfg_name}, "
                               f"Ts={cfg.Ts} s, N={cfg.N}, "
                               f"M={cfg.M}, estimator={self.est_mode}/"
                               f"{controller.disturbance_model}")

    @property
    def controller(self) -> GuardedController:
        """The controller in use (the responder's; rebuilt by parameter changes)."""
        return self.responder.controller

    # ------------------------------------------------------------------ configuration
    def _build(self, cfg) -> GuardedController:
        """The controller ``cfg.controller`` names (quad_mpc.controllers.params)."""
        self.mpc_config = build(MpcConfig, cfg.mpc)
        controller = build_controller(cfg, self.vehicle, self.measured,
                                      realtime=self.mode == "realtime")
        if isinstance(controller.controller, SafeController):
            self.get_logger().error(f"{controller.controller.reason}: flying the safe "
                                    "command (hover thrust) instead")
        return controller

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        rebuild = ("mpc.", "estimator.", f"{self.get_parameter('controller').value}.")
        if not any(n.startswith(rebuild) for n in changes):
            try:
                self.schema_values(changes)
            except QuadError as exc:
                return self.refuse(str(exc))
            return SetParametersResult(successful=True)
        try:
            controller = self._build(self.schema_values(changes))
        except (QuadError, ValueError, TypeError) as exc:
            return self.refuse(str(exc))
        self.responder.controller = controller
        self.get_logger().info("controller rebuilt with the new parameters")
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ start handshake
    def _on_run_config(self, msg: String) -> None:
        """The simulator's announced configuration: agree (and confirm it once a reference
        is held), or refuse the run with one clear error naming both values."""
        decision = self.protocol.on_announcement(msg.data)
        if decision.kind == "malformed":
            self._reject("run configuration", ValueError(decision.message))
        elif decision.kind == "other_run":
            self.get_logger().warning(clip(decision.message), throttle_duration_sec=1.0)
        elif decision.kind == "refused":
            self.get_logger().error(decision.message)
            self.exit_code = 2
            self.finished = True
        elif decision.kind == "agreed":
            if decision.mismatch:
                self.get_logger().warning(f"the simulator runs a deliberate model mismatch "
                                          f"(plant.mismatch {decision.mismatch}): the true "
                                          "vehicle differs from this controller's model")
            self._confirm()

    def _confirm(self) -> None:
        """Publish the confirmation once the protocol's conditions hold (retried by a timer:
        a reader of the commands, e.g. a recorder, may not be matched yet)."""
        confirmation = self.protocol.confirmation(
            self.get_fully_qualified_name(), self.supervisor.reference is not None,
            self.pub_u.get_subscription_count(), self.start_without_reference)
        if confirmation is not None:
            self.pub_ready.publish(String(data=confirmation.to_json()))
            self.get_logger().info("configuration agreed with the simulator; ready")

    # ------------------------------------------------------------------ inputs
    def _reject(self, what: str, exc: Exception) -> None:
        count = self.supervisor.rejected()
        if not self.quiet(f"{what} rejected"):
            self.get_logger().warning(clip(f"{what} rejected ({count} so far): {exc}"))

    def _now(self) -> int | None:
        """The node clock [ns] if it relates to the stamps (realtime, use_sim_time), else None.

        On sim time the clock reads 0 until the first /clock arrives; before that (or in a rig
        that publishes none, e.g. ``replay --regression``) it says nothing about the stamps.
        """
        if not self.clock_relates:
            return None
        now = self.get_clock().now().nanoseconds
        return None if now == 0 and self.use_sim_time else now

    def _on_reference(self, msg: ReferenceTrajectory) -> None:
        try:
            traj, start_ns = cv.msg_to_reference(msg)
        except (QuadError, ValueError) as exc:
            self._reject("reference", exc)
            return
        stamp = cv.time_to_ns(msg.header.stamp)
        cause = self.supervisor.check_reference(stamp, start_ns, msg.revision, self._now())
        if cause is not None:
            self.report_rejection(self.supervisor.references, f"reference (stamp, revision) "
                                  f"({stamp} ns, {msg.revision}) as key", cause,
                                  revision_key(stamp, msg.revision) if stamp >= 0 else stamp)
            return
        self.supervisor.set_reference(traj, start_ns)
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
        stamp = msg.stamp_ns
        screen = self.protocol.screen_input(msg.run_token, stamp, msg.sequence)
        if screen.kind == "resent":
            self._answer_again(stamp)
            return
        if screen.kind == "foreign":
            if screen.lost and not self.quiet("foreign measurements lost"):
                self.get_logger().warning(
                    f"{screen.lost} measurement(s) of a foreign sender (token {msg.run_token})"
                    f" before number {msg.sequence} never arrived "
                    f"({self.protocol.input_gaps.foreign_missing} of foreign senders so far)")
            self._foreign("measurement", msg.run_token, stamp)
            return
        try:
            _, y = cv.measurement_values(msg, expected=self.measured)
        except (QuadError, ValueError) as exc:
            self._invalid("measurement", exc, stamp)
            return
        missing = self.meas_guard.missing
        if self.stamp_ok(self.meas_guard, "measurement", stamp, self._now()):
            if self.meas_guard.missing > missing and not self.quiet("measurements lost"):
                self.get_logger().warning(
                    f"{self.meas_guard.missing - missing} measurement(s) before t="
                    f"{stamp * 1e-9:.3f} s never arrived ({self.meas_guard.missing} so far)")
            self._answer(self.supervisor.take(stamp, y, time.monotonic()))

    def _foreign(self, what: str, token: int, stamp: int) -> None:
        self.meas_guard.reject(Cause.FOREIGN)
        self.report_rejection(self.meas_guard, what, Cause.FOREIGN, stamp, token=token,
                              pairing=self.protocol.pairing)

    def _invalid(self, what: str, exc: Exception, stamp: int) -> None:
        """A bad input of a known stamp: rejected; lockstep answers it with the safe command."""
        self._reject(what, exc)
        if self.mode == "lockstep" and self.supervisor.answerable(stamp):
            self._publish_safe(stamp, ControlMode.INVALID_INPUT)

    def _answer_again(self, stamp: int) -> None:
        """A lockstep simulator re-sent the measurement stamped ``stamp`` (it has waited
        ``resend_period`` for the answer): the same command again, bytes and sequence number
        unchanged, so the estimator and the plan see it once. Not answered yet (waiting for
        the reference): the pending answer will be."""
        data = self.protocol.answer_again(stamp)
        if data is not None:
            self.pub_u.publish(data)
        self.get_logger().info(f"measurement t={stamp * 1e-9:.3f} s received again "
                               f"({'answered again' if data is not None else 'not answered yet'}"
                               f"; {self.protocol.repeats} so far)", throttle_duration_sec=1.0)

    def _on_state(self, msg: QuadState) -> None:
        stamp = cv.time_to_ns(msg.header.stamp)
        if self.protocol.screen_input(msg.run_token, stamp, 0).kind == "foreign":
            self._foreign("state", msg.run_token, stamp)
            return
        if stamp % self.ts_ns:
            return   # passthrough: only the control instants of the fine state grid
        try:
            y = cv.msg_to_state(msg)
        except (QuadError, ValueError) as exc:
            self._invalid("state", exc, stamp)
            return
        if self.stamp_ok(self.meas_guard, "state", stamp, self._now()):
            self._answer(self.supervisor.take(stamp, y, time.monotonic()))

    def _check_pending(self) -> None:
        self._confirm()
        self._answer(self.supervisor.due(time.monotonic(), self.ref_wait))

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
        """Realtime: the safe command now; the timer repeats it until fresh data."""
        if self.supervisor.mark_stale(time.monotonic()):
            self._on_timer()

    def _on_reference_source_lost(self) -> None:
        self.get_logger().info("reference publisher gone: the last reference stays in use "
                               "(reference_timeout applies past its end)")

    def _on_timer(self) -> None:
        self._answer(self.supervisor.tick(self.get_clock().now().nanoseconds, time.monotonic()))

    # ------------------------------------------------------------------ outputs
    def _answer(self, answer: Answer | None) -> None:
        if answer is None or answer.kind in ("defer", "latest"):
            return
        if answer.note:
            self.get_logger().warning(answer.note)
        if answer.kind == "safe":
            self._publish_safe(answer.stamp, answer.mode)
        else:
            self._publish(self.responder.control(answer.stamp, answer.y, answer.reference,
                                                 answer.mode))

    def _publish_safe(self, stamp: int, mode: ControlMode) -> None:
        self._publish(self.responder.safe(stamp, mode))

    def _publish(self, reply: Reply) -> None:
        """The reply as messages: the command (the run's token, the next sequence number),
        its status, the predicted path; its warning logged (throttled per kind)."""
        if reply.warning and not (reply.quiet and self.quiet(reply.quiet)):
            self.get_logger().warning(reply.warning)
        if reply.solve_time is not None:
            self.solve_times.add(reply.solve_time)
        stamp = reply.stamp
        token, sequence = self.protocol.next_command(stamp)
        data = cv.control_to_cdr(reply.u, stamp, stamp + self.ts_ns, token, sequence,
                                 reply.frame_id)
        self.protocol.sent(stamp, data)
        self.pub_u.publish(data)
        if reply.status is not None:
            self.pub_status.publish(cv.status_to_cdr(stamp, **reply.status))
        if reply.predicted is not None:
            pred = reply.predicted
            stamps = [stamp + i * self.ts_ns for i in range(len(pred))]
            self.pub_path.publish(cv.path_enu_cdr(pred[:, 0:3], pred[:, 8], stamps, stamp))
            self.pub_markers.publish_path(pred[:, 0:3], stamp)

    def on_stop(self) -> None:
        self._publish(self.responder.stop())
        self.pub_u.wait_for_all_acked(Duration(seconds=1.0))
        self.get_logger().info(f"stopped after publishing a final safe command; "
                               f"{self.responder.summary()}")


def main(args=None) -> int:
    return main_for(MpcNode, args)


if __name__ == "__main__":
    sys.exit(main())
