"""``sim_node``: the nonlinear 6-DOF plant (quad_sim.Plant) and its sensor on the ROS graph.

Publishes ``/quad/state`` (true state, quad_msgs/QuadState) on a fine grid (``output_period``),
``/clock`` and ``/quad/odom`` (ENU mirror) on it or on the coarser ``mirror_period`` grid (both
are derived from the state: ``reproduce`` runs publish them at the control instants only), and
``/quad/measurement`` (noisy sensor output, at every control instant); subscribes to
``/quad/control``.

Start handshake (lockstep; specified in docs/protocol.md, the rules are
:class:`quad_mpc.lockstep.SimulatorSide`): the node announces its configuration on
``/quad/run_config`` (latched JSON: control period, output period, mode, nominal vehicle,
deliberate mismatch, run token, protocol version) and
starts the run only once a controller has confirmed it on ``/quad/controller_ready`` (mpc_node
does so once it agrees, holds a reference and its command publisher is matched with the
announced ``control_readers``, ``min_measurement_subscribers``), that controller's measurement
subscription is matched, and ``min_state_subscribers`` / ``min_measurement_subscribers`` are
met. So the nodes
can be started in any order and at any pace without losing the t = 0 measurement.

Modes (parameter ``mode``, read-only):

lockstep (default)
    Simulated time advances only when the control answering the current control instant has
    arrived (its header.stamp equals the measurement's). A run is deterministic and runs as
    fast as the nodes allow. If no matching control arrives within ``lockstep_timeout`` wall
    seconds, the simulator logs it and either holds the last applied input for one control
    period (``on_timeout: hold``; hover thrust if there was none) or ends the run with exit
    code 3 (``on_timeout: stop``). It never hangs. A controller that disappears from the graph
    without its final safe command (crashed or killed: /quad/control loses its last publisher,
    or, with a foreign publisher on the topic, the paired controller is no longer among its
    publishers while a control is awaited) ends the run at once with ``on_timeout: stop``,
    instead of after the timeout. After each ``resend_period`` without the control, the
    awaited measurement is published again, unchanged (same stamp, same sequence number): a
    flood on the measurement topic can push it out of the controller's queue, a full control
    queue can drop the answer, and DDS reports neither. The controller answers a repeat with
    the same command; a second copy of an applied command is dropped (counted as a repeated
    answer, not as a rejection).
realtime
    A wall-clock timer advances the plant by ``output_period`` per tick with the latest control;
    late controls are applied when they arrive and their latency (wall time from measurement to
    control) is logged at shutdown. A silent controller means the last input is held
    (hover thrust before the first control).

Time integrity (:mod:`quad_mpc.stamps`): a well-formed control whose stamp is negative, a
duplicate of or older than the last applied one, or more than ``stamp_tolerance`` past the
simulated time is rejected before it reaches the plant; in lockstep so is one whose stamp is not
the awaited control instant (``not_awaited``: e.g. a late answer after a timeout). Rejections
are counted per cause, logged (throttled, <= 1 KB) and listed in the stop summary.

Pairing (:class:`quad_mpc.stamps.Pairing`): each run draws a random run token (not from the
seed: the run's numbers do not depend on it), announced in ``/quad/run_config`` and carried by
every measurement (numbered 1, 2, ... like the controls) and state. Only a controller
confirmation with that token starts the run; from then on a control with any other token
(another vehicle's controller, a replayed earlier run, a source that sets none) is rejected
before anything else is done with it, counted (``foreign``) and logged. Controls carry a
sequence number per token: gaps in it are commands lost on the way, counted for the paired
controller and for each foreign sender that numbers its commands (logged, in the stop summary;
QoS message-lost events are not armed: ``QuadNode.watch``). The control subscription keeps every
sample (``qos.PAIRED_INPUT``), so a flood on the topic cannot push the controller's command out
of the queue.

The run ends at ``duration`` simulated seconds (0 = run until stopped): the node waits until
subscribers acknowledged every message, then exits with code 0. If the vehicle leaves the
model's validity (pitch at +-90 deg, non-finite state) the run ends with exit code 4 and the
reason is logged.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np
from rclpy.duration import Duration
from nav_msgs.msg import Odometry
from quad_msgs.msg import ControlInput, Measurement, QuadState
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from quad_sim.config.base import build
from quad_mpc.ros import conversions as cv
from quad_mpc.lockstep import SimulatorSide, Step
from quad_mpc.ros.health import SimulatorHealth   # /diagnostics
from quad_mpc.ros.markers import FlownMarkers
from quad_mpc.ros.node import SERVE_ENV, QuadNode, main_for
from quad_mpc.ros.qos import DATA, GRID, LATCHED, PAIRED_INPUT, with_deadline
from quad_mpc.ros.tf import TfBroadcaster
from quad_mpc.startwait import GraphCounts, StartConditions, StartWait
from quad_mpc.stamps import Cause, clip, draw_token
from quad_mpc.topics import NAMES as TOPICS   # relative: resolved in the node's namespace
from quad_sim.dynamics import hover_input
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams
from quad_sim.plant import COMPILE_AFTER, Plant, compiled_kernel
from quad_sim.sensor import Sensor
from quad_sim.simulator import GridPoint, Simulator
from quad_sim.simulator import Measurement as SimMeasurement

#: [s] wall time the end of a run waits, in all, for every subscriber's acknowledgement.
ACK_WAIT = 10.0


def _load_kernel(params: VehicleParams, dt_internal: float) -> None:
    """Load the compiled plant sub-steps (quad_sim.kernel) and their cached machine code (a
    throwaway plant steps once), so that no control step pays for it."""
    try:
        if compiled_kernel() is not None:
            Plant(params, dt_internal=dt_internal, compiled=True).step(
                np.zeros(12), hover_input(params), dt_internal)
    except Exception:   # the run's plant goes on with whatever loaded (or its Python loop)
        pass


class SimNode(QuadNode):
    """Holds a :class:`quad_sim.simulator.Simulator` (plant and sensor on the control and
    output grids, the object the in-process loop holds too) and the protocol's
    :class:`quad_mpc.lockstep.SimulatorSide`."""

    sim_time_default = False   # the simulator is the clock

    def __init__(self, fleet=None, **kwargs) -> None:
        super().__init__("sim_node", **kwargs)
        # In a fleet (quad_mpc.ros.nodes.fleet_node) this node is one vehicle: the fleet
        # publishes /clock, starts every vehicle together and advances them together.
        self.fleet = fleet
        cfg = self.declare_schema()
        self.config = cfg
        self.mode, self.duration = cfg.mode, cfg.duration
        self.min_meas_subs = cfg.min_measurement_subscribers
        self.publish_odom = cfg.publish_odom
        self.mirror_ns = cv.seconds_to_ns(cfg.mirror_period)   # /clock, /quad/odom grid
        ts, out = cfg.control_period, cfg.output_period
        self.ts_ns = cv.seconds_to_ns(ts)
        nominal = build(VehicleParams, cfg.vehicle)
        plant = cfg.plant
        self.sim = Simulator(
            Plant(nominal.scaled(**dict(plant.mismatch)), dt_internal=plant.dt_internal,
                  input_disturbances=plant.input_disturbances, external=plant.external,
                  seed=cfg.seed, compiled=None if self.mode == "lockstep" else False),
            Sensor(indices=cfg.sensor.indices, noise_std=cfg.sensor.noise_std, seed=cfg.seed),
            plant.initial_state, self.ts_ns, cv.seconds_to_ns(out),
            duration_ns=cv.seconds_to_ns(self.duration))
        substeps = self.duration / plant.dt_internal
        if self.mode == "lockstep" and (os.environ.get(SERVE_ENV) == "1" or not self.duration
                                        or substeps >= COMPILE_AFTER):
            # The compiled sub-steps (numba, the same states bit for bit: quad_sim.plant) cost
            # a tenth of the Python loop's, on the critical path of every control step
            # (11 us instead of ~90 us per 20 ms step, 1 kHz RK4). Loading them takes
            # 0.3-0.5 s of CPU: done while the start handshake runs, by a served process
            # (it keeps them for its later runs) or for a run long enough to repay it; the
            # plant switches to them (compiled=None) at its next step after they are loaded.
            threading.Thread(target=_load_kernel, args=(nominal, plant.dt_internal),
                             name="load-kernel", daemon=True).start()
        self.indices = bytes(int(i) for i in self.sim.sensor.indices)   # Measurement.indices
        self.hover = hover_input(nominal)
        deadline = cfg.measurement_deadline

        self.u = None                 # input being applied
        self.awaiting_cdr = b""       # the awaited measurement as sent (re-sent unchanged)
        self.started = False
        self.rejected = 0
        mismatch = {k: v for k, v in dict(cfg.plant.mismatch).items() if v != 1.0}
        self.protocol = SimulatorSide(
            ts, out, draw_token(),   # OS entropy: the run's numbers stay the seed's
            lockstep=self.mode == "lockstep", timeout=cfg.lockstep_timeout,
            on_timeout=cfg.on_timeout, resend_period=cfg.resend_period,
            stamp_tolerance_ns=cv.seconds_to_ns(cfg.stamp_tolerance),
            vehicle=cfg.vehicle.model_dump(mode="json"), mismatch=mismatch,
            duration=cfg.duration, control_readers=self.min_meas_subs)
        self.start_wait = StartWait(cfg.start_timeout, delay=cfg.start_delay)

        self.pub_state = self.create_publisher(QuadState, TOPICS["state"], GRID)
        self.pub_meas = self.create_publisher(Measurement, TOPICS["measurement"],
                                              with_deadline(DATA, deadline))
        self.pub_odom = self.create_publisher(Odometry, TOPICS["odom"], DATA)
        self.pub_clock = (self.create_publisher(Clock, TOPICS["clock"], DATA)
                          if fleet is None else None)
        self.tf = TfBroadcaster(self) if cfg.publish_tf else None
        # body and flown path markers
        self.markers = FlownMarkers(self, nominal.arm_length) if cfg.publish_markers else None
        self.diagnose("simulation", SimulatorHealth(self))   # /diagnostics
        self.start_conditions = StartConditions(
            lockstep=self.mode == "lockstep", min_state_readers=cfg.min_state_subscribers,
            min_measurement_readers=self.min_meas_subs, state_topic=self.pub_state.topic_name,
            measurement_topic=self.pub_meas.topic_name, control_topic=TOPICS["control"])
        # Raw: the few fields this node reads come straight from the bytes (quad_mpc.cdr).
        self.create_subscription(ControlInput, TOPICS["control"], self._on_control, PAIRED_INPUT,
                                 raw=True, event_callbacks=self.watch(TOPICS["control"],
                                                            self._on_controller_lost))
        self.pub_run_config = self.create_publisher(String, TOPICS["run_config"], LATCHED)
        self.create_subscription(String, TOPICS["controller"], self._on_controller_ready,
                                 LATCHED)
        self._announce()
        period = out if self.mode == "realtime" else 0.005
        self.timer = self.create_timer(period, self._tick)
        self.get_logger().info(
            f"sim_node ready: mode={self.mode} Ts={ts} s output={out} s duration="
            f"{self.duration or 'unbounded'} s, waiting for a controller to confirm the "
            "configuration (it does once it holds a reference)")

    # ------------------------------------------------------------------ publishing
    def _publish_grid(self, points: list[GridPoint]) -> None:
        """/quad/state for each output-grid point, /clock and /quad/odom (derived from it) on
        the points of the ``mirror_period`` grid."""
        # CDR bytes, not message objects: a third of the cost (quad_mpc.cdr).
        for p in points:
            mirror = not self.mirror_ns or p.t_ns % self.mirror_ns == 0
            if mirror and self.pub_clock is not None:
                self.pub_clock.publish(cv.clock_to_cdr(p.t_ns))
            self.pub_state.publish(cv.state_to_cdr(p.x, p.t_ns, p.rotor_speeds,
                                                   self.protocol.run_token))
            if self.publish_odom and mirror:
                self.pub_odom.publish(cv.odometry_to_cdr(p.x, p.t_ns))
            if self.tf is not None and mirror:
                self.tf.publish(p.x, p.t_ns)
            if self.markers is not None and mirror:
                self.markers.add(p.x, p.t_ns)

    def _publish_measurement(self, m: SimMeasurement) -> None:
        """The sensor output at a control instant."""
        sequence = self.protocol.measurement_sent(m.t_ns, time.monotonic())
        data = cv.measurement_to_cdr(self.indices, m.y, m.t_ns, self.protocol.run_token,
                                     sequence)
        self.pub_meas.publish(data)
        self.awaiting_cdr = data

    def _resend(self, waited: float) -> None:
        """Publish the awaited measurement again (:class:`SimulatorSide` says when: a flood
        from another writer can push it out of the controller's keep-last queue, or a full
        keep-all queue drops it, and DDS raises no event for that)."""
        p = self.protocol
        self.pub_meas.publish(self.awaiting_cdr)
        self.get_logger().warning(
            f"no control for t={p.awaiting_ns * 1e-9:.3f} s after {waited:.1f} s: "
            f"measurement sent again (#{p.resends}; {p.resent_total} re-sent in all)",
            throttle_duration_sec=1.0)

    def _end_run(self, code: int, why: str) -> None:
        self.protocol.end()
        self.timer.cancel()
        # Lossless hand-over to the recorder before exiting: a reader that has not acknowledged
        # a sample gets it repaired only while this writer exists. ACK_WAIT in all (it was 2 s
        # per topic: a recorder catching up after a stall under CPU load can need longer);
        # bounded, since a killed reader stays matched until its lease ends.
        deadline = time.monotonic() + ACK_WAIT
        for pub in (self.pub_state, self.pub_meas, self.pub_clock, self.pub_odom,
                    *(self.tf.publishers if self.tf else ())):
            if pub is not None and not pub.wait_for_all_acked(Duration(
                    seconds=max(0.1, deadline - time.monotonic()))):
                self.get_logger().warning(
                    f"{pub.topic_name}: not every subscriber acknowledged the last messages "
                    f"within {ACK_WAIT:.0f} s: a reader may miss them")
        log = self.get_logger().info if code == 0 else self.get_logger().error
        log(f"run ended at t={self.sim.t_ns * 1e-9:.3f} s: {why}")
        self.exit_code = code
        self.finished = True
        if self.fleet is not None:
            self.fleet.vehicle_ended(self)

    # ------------------------------------------------------------------ simulation
    def advance(self, u: np.ndarray, max_periods: int | None = None) -> None:
        """Advance the simulator holding u and publish what it produced (a fleet calls it
        for each vehicle once all their inputs are in)."""
        step = self.sim.advance(u, max_periods)
        if step.measurement is not None:
            # The measurement goes first: in lockstep the controller works on it while
            # the grid messages are published (bench_lockstep, 50 Hz: 6.4x -> 8.5x).
            self._publish_measurement(step.measurement)
        self._publish_grid(step.points)
        if step.error:
            self._end_run(4, f"vehicle left the model's validity: {step.error}")
        elif step.done:
            self._end_run(0, "duration reached")

    def _tick(self) -> None:
        if not self.started:
            self._maybe_start()
            return
        if self.mode == "realtime":
            self.advance(self.hover if self.u is None else self.u, max_periods=1)
            return
        p, now = self.protocol, time.monotonic()
        if p.presence_due(now) and not self._controller_publishes():
            self._on_controller_lost()
            if self.finished:
                return
        awaited, waited = p.awaiting_ns, p.waited(now)
        step = p.tick(now)
        if step in (Step.STOP_SILENT, Step.HOLD):
            self.get_logger().warning(
                f"no control for t={awaited * 1e-9:.3f} s within {p.timeout} s (timeout "
                f"#{p.timeouts}): {p.on_timeout}")
            if step is Step.STOP_SILENT:
                self._end_run(3, "controller silent (lockstep timeout)")
            else:
                self._apply(self.hover if self.u is None else self.u)
        elif step is Step.RESEND:
            self._resend(waited)

    def _apply(self, u: np.ndarray) -> None:
        """Advance holding u now, or in a fleet once every vehicle has its input."""
        if self.fleet is None:
            self.advance(u)
        else:
            self.fleet.submit(self, u)

    def _maybe_start(self) -> None:
        if self.fleet is None and self.ready():   # a fleet starts its vehicles together
            self.start()

    def ready(self) -> bool:
        """The start conditions hold (for ``start_delay`` already); see the module doc."""
        missing = self.missing_for_start()
        message, timed_out = self.start_wait.update(missing, time.monotonic())
        if message:
            (self.get_logger().error if timed_out else self.get_logger().info)(message)
        if timed_out:
            self._end_run(2, "start conditions not met within start_timeout")
            return False
        if not self.start_wait.held(not missing, time.monotonic()):
            return False
        twins = self.twins(self.get_fully_qualified_name(), self.protocol.controller_node)
        if twins:
            self._end_run(2, f"more than one node named {' and '.join(twins)} in the graph "
                          "(two vehicles with the same namespace?): refusing to start")
        return twins == []

    def missing_for_start(self) -> list[str]:
        """The start conditions that do not hold yet (empty: ready), named for the log."""
        state_readers = self.pub_state.get_subscription_count()
        if self.mode != "lockstep":
            return self.start_conditions.missing(GraphCounts(state_readers))
        confirmed = self.protocol.confirmed
        return self.start_conditions.missing(GraphCounts(
            state_readers, self.pub_meas.get_subscription_count(),
            self.count_publishers(TOPICS["control"]), self.count_subscribers(TOPICS["control"]),
            confirmed, confirmed and self._controller_subscribed()),
            self.protocol.controller_node)

    def start(self) -> None:
        """Start the run: the t = 0 measurement and state."""
        self.started = True
        self.protocol.start()
        if self.pub_clock is not None and self.count_publishers(TOPICS["clock"]) > 1:
            self.get_logger().warning("another node publishes /clock: two simulators in one "
                                      "graph give it two time lines; fly several vehicles as "
                                      "one fleet (fleet_node) on one clock")
        self.get_logger().info("controller connected: starting the run")
        self._publish_measurement(self.sim.measure())
        self._publish_grid([self.sim.current()])

    def _controller_publishes(self) -> bool:
        """The paired controller is still among the control topic's publishers (the
        matched event alone fires only once the last publisher is gone, so a foreign
        publisher on the topic would hide the controller's death until lockstep_timeout)."""
        if self.protocol.controller_node is None:
            return True
        return any(f"{i.node_namespace.rstrip('/')}/{i.node_name}" == self.protocol.controller_node
                   for i in self.get_publishers_info_by_topic(TOPICS["control"]))

    def _controller_subscribed(self) -> bool:
        for info in self.get_subscriptions_info_by_topic(self.pub_meas.topic_name):
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if name == self.protocol.controller_node:
                return True
        return False

    def _announce(self) -> None:
        """The run configuration, latched: what a controller must agree with."""
        self.pub_run_config.publish(String(data=self.protocol.announcement().to_json()))

    def _on_controller_ready(self, msg: String) -> None:
        verdict = self.protocol.on_confirmation(msg.data)
        if verdict.kind == "paired" and verdict.first:
            self.get_logger().info(verdict.message)
        elif verdict.kind == "version":
            self._end_run(2, verdict.message)
        elif verdict.kind in ("foreign", "malformed"):
            # another run's confirmation (an earlier run replayed, another vehicle's
            # controller), or not a confirmation at all
            self.get_logger().warning(clip(verdict.message), throttle_duration_sec=1.0)
        # "refused": a controller that refused the run says why itself

    def _on_controller_lost(self) -> None:
        if not self.started or self.finished:
            return
        step = self.protocol.controller_absent()
        if step is Step.STOPPED:
            self.get_logger().info("controller stopped (its final safe command arrived)")
        elif step in (Step.LOST, Step.STOP_LOST):
            self.get_logger().error(
                f"controller lost: {self.protocol.controller_node} no longer publishes on "
                "/quad/control and no final safe command came (crashed or killed?)")
            if step is Step.STOP_LOST:
                self._end_run(3, "controller lost")

    def _on_control(self, data: bytes) -> None:
        try:
            msg = cv.control_from_cdr(data)
        except ConfigError as exc:
            self._reject_control(exc)
            return
        p = self.protocol
        screen = p.screen_control(msg.run_token, msg.stamp_ns, msg.sequence, msg.frame_id)
        if screen.kind == "repeat":
            return   # the answer to a re-sent measurement, applied already
        if screen.lost and not self.quiet("controls lost"):
            who = ("the controller" if screen.kind == "take"
                   else f"a foreign sender (token {msg.run_token})")
            self.get_logger().warning(
                f"{screen.lost} control(s) of {who} before number {msg.sequence} never "
                f"arrived ({p.control_gaps.partner.missing} of the controller's, "
                f"{p.control_gaps.foreign_missing} of foreign senders so far)")
        if screen.kind == "foreign":
            self.report_rejection(p.guard, "control", screen.cause, msg.stamp_ns,
                                  token=msg.run_token, pairing=p.pairing)
            return
        try:
            u = cv.control_values(msg)
        except ConfigError as exc:
            self._reject_control(exc)
            return
        verdict = p.accept_control(msg.stamp_ns, time.monotonic(), self.sim.t_ns, msg.sequence)
        if verdict.kind == "rejected":
            if verdict.cause is not Cause.NOT_AWAITED or p.awaiting_ns is not None:
                self.report_rejection(p.guard, "control", verdict.cause, msg.stamp_ns,
                                      self.sim.t_ns)
        elif verdict.kind == "latest":
            self.u = u
        elif verdict.kind == "apply":
            self.u = u
            self._apply(u)

    def _reject_control(self, exc: Exception) -> None:
        self.rejected += 1
        if not self.quiet("control rejected"):
            self.get_logger().warning(clip(f"control rejected ({self.rejected} so far): {exc}"))

    def on_stop(self) -> None:
        for line in self.protocol.summary(self.rejected):
            self.get_logger().info(line)


def main(args=None) -> int:
    return main_for(SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
