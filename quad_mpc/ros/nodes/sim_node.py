"""``sim_node``: the nonlinear 6-DOF plant (quad_sim.Plant) and its sensor on the ROS graph.

Publishes ``/quad/state`` (true state, quad_msgs/QuadState) on a fine grid (``output_period``),
``/clock`` and ``/quad/odom`` (ENU mirror) on it or on the coarser ``mirror_period`` grid (both
are derived from the state: ``reproduce`` runs publish them at the control instants only), and
``/quad/measurement`` (noisy sensor output, at every control instant); subscribes to
``/quad/control``.

Start handshake (lockstep): the node announces its configuration on ``/quad/run_config``
(latched JSON: control period, output period, mode, nominal vehicle, deliberate mismatch) and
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

import json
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

from quad_mpc.config.base import build
from quad_mpc.ros import conversions as cv
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.ros.node import SERVE_ENV, QuadNode, main_for
from quad_mpc.ros.qos import DATA, GRID, LATCHED, PAIRED_INPUT, with_deadline
from quad_mpc.stamps import Cause, Pairing, SenderGaps, StampGuard, clip, draw_token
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

#: While a lockstep control is awaited, the paired controller is looked for among the
#: control topic's publishers this often [s wall] (a graph query: not on every step).
PRESENCE_PERIOD = 0.5


class SimNode(QuadNode):
    """Holds a :class:`quad_sim.simulator.Simulator` (plant and sensor on the control and
    output grids, the object the in-process loop holds too)."""

    sim_time_default = False   # the simulator is the clock

    def __init__(self, fleet=None, **kwargs) -> None:
        super().__init__("sim_node", **kwargs)
        # In a fleet (quad_mpc.ros.nodes.fleet_node) this node is one vehicle: the fleet
        # publishes /clock, starts every vehicle together and advances them together.
        self.fleet = fleet
        cfg = self.declare_schema()
        self.config = cfg
        self.mode, self.duration = cfg.mode, cfg.duration
        self.timeout, self.on_timeout = cfg.lockstep_timeout, cfg.on_timeout
        self.resend_period = cfg.resend_period
        self.min_subs, self.start_delay = cfg.min_state_subscribers, cfg.start_delay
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
        self.awaiting_ns = None       # stamp of the measurement waiting for its control
        self.awaiting_cdr = b""       # that measurement as sent (re-sent unchanged)
        self.resends = 0              # re-sends of the awaited measurement so far (this step)
        self.resent_at = 0.0          # wait [s] at the last of them
        self.resent_total = 0
        self.meas_sequence = 0        # measurements published with this run's token
        self.applied = (None, None)   # (stamp, sequence) of the last control applied
        self.repeats = 0              # repeated answers to a re-sent measurement (dropped)
        self.presence_checked = 0.0   # wait [s] at which the controller was last looked for
        self.controller_gone = False  # its loss (or stop) was reported
        self.sent_wall = {}           # stamp -> wall time the measurement was sent (latency)
        self.latencies = []
        self.started = False
        self.ready_since = None
        self.timeouts = 0
        self.rejected = 0
        self.controller_stopped = False   # its final safe command arrived
        self.controller_node = None       # fully qualified name of the confirmed controller
        self.guard = StampGuard(cv.seconds_to_ns(cfg.stamp_tolerance))
        self.pairing = Pairing(draw_token())   # OS entropy: the run's numbers stay the seed's
        self.control_gaps = SenderGaps()       # commands lost, the controller's and foreign

        self.pub_state = self.create_publisher(QuadState, TOPICS["state"], GRID)
        self.pub_meas = self.create_publisher(Measurement, TOPICS["measurement"],
                                              with_deadline(DATA, deadline))
        self.pub_odom = self.create_publisher(Odometry, TOPICS["odom"], DATA)
        self.pub_clock = (self.create_publisher(Clock, TOPICS["clock"], DATA)
                          if fleet is None else None)
        # Raw: the few fields this node reads come straight from the bytes (quad_mpc.ros.cdr).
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
        # CDR bytes, not message objects: a third of the cost (quad_mpc.ros.cdr).
        for p in points:
            mirror = not self.mirror_ns or p.t_ns % self.mirror_ns == 0
            if mirror and self.pub_clock is not None:
                self.pub_clock.publish(cv.clock_to_cdr(p.t_ns))
            self.pub_state.publish(cv.state_to_cdr(p.x, p.t_ns, p.rotor_speeds,
                                                   self.pairing.token))
            if self.publish_odom and mirror:
                self.pub_odom.publish(cv.odometry_to_cdr(p.x, p.t_ns))

    def _publish_measurement(self, m: SimMeasurement) -> None:
        """The sensor output at a control instant."""
        if len(self.sent_wall) > 1000:   # unanswered instants (realtime, silent control)
            self.sent_wall.clear()
        self.sent_wall[m.t_ns] = time.monotonic()
        self.meas_sequence += 1
        data = cv.measurement_to_cdr(self.indices, m.y, m.t_ns, self.pairing.token,
                                     self.meas_sequence)
        self.pub_meas.publish(data)
        self.awaiting_ns = m.t_ns if self.mode == "lockstep" else None
        self.awaiting_cdr, self.resends, self.resent_at = data, 0, 0.0
        self.presence_checked = 0.0

    def _resend(self, waited: float) -> None:
        """Publish the awaited measurement again once per ``resend_period`` without its
        control: a flood from another writer can push it out of the controller's keep-last
        queue (or a full keep-all queue drops it), and DDS raises no event for that."""
        if not self.resend_period or waited - self.resent_at < self.resend_period:
            return
        self.resends += 1
        self.resent_total += 1
        self.resent_at = waited
        self.pub_meas.publish(self.awaiting_cdr)
        self.get_logger().warning(
            f"no control for t={self.awaiting_ns * 1e-9:.3f} s after {waited:.1f} s: "
            f"measurement sent again (#{self.resends}; {self.resent_total} re-sent in all)",
            throttle_duration_sec=1.0)

    def _end_run(self, code: int, why: str) -> None:
        self.awaiting_ns = None
        self.timer.cancel()
        # Lossless hand-over to the recorder before exiting: a reader that has not acknowledged
        # a sample gets it repaired only while this writer exists. ACK_WAIT in all (it was 2 s
        # per topic: a recorder catching up after a stall under CPU load can need longer);
        # bounded, since a killed reader stays matched until its lease ends.
        deadline = time.monotonic() + ACK_WAIT
        for pub in (self.pub_state, self.pub_meas, self.pub_clock, self.pub_odom):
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
    def _advance(self, u: np.ndarray, max_periods: int | None = None) -> None:
        """Advance the simulator holding u and publish what it produced."""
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
            self._advance(self.hover if self.u is None else self.u, max_periods=1)
            return
        if self.awaiting_ns is not None:
            waited = time.monotonic() - self.sent_wall.get(self.awaiting_ns, time.monotonic())
            if waited >= self.presence_checked + PRESENCE_PERIOD:
                self.presence_checked = waited
                if not self._controller_publishes():
                    self._on_controller_lost()
                    if self.finished:
                        return
            if waited > self.timeout and self._resend_had_its_chance(waited):
                self.timeouts += 1
                self.get_logger().warning(
                    f"no control for t={self.awaiting_ns * 1e-9:.3f} s within "
                    f"{self.timeout} s (timeout #{self.timeouts}): {self.on_timeout}")
                if self.on_timeout == "stop":
                    self._end_run(3, "controller silent (lockstep timeout)")
                    return
                self.awaiting_ns = None
                self._apply(self.hover if self.u is None else self.u)
                return
            self._resend(waited)

    def _resend_had_its_chance(self, waited: float) -> bool:
        """The timeout may apply: re-sends are off (or not sooner than the timeout), or the
        last one is ``resend_period`` old. A tick delayed past the timeout (this node was
        starved, e.g. while it worked through a flood) re-sends first instead of giving up."""
        if not 0 < self.resend_period < self.timeout:
            return True
        return self.resends > 0 and waited - self.resent_at >= self.resend_period

    def _apply(self, u: np.ndarray) -> None:
        """Advance holding u now, or in a fleet once every vehicle has its input."""
        if self.fleet is None:
            self._advance(u)
        else:
            self.fleet.submit(self, u)

    def _maybe_start(self) -> None:
        if self.fleet is None and self.ready():   # a fleet starts its vehicles together
            self.start()

    def ready(self) -> bool:
        """The start conditions hold (for ``start_delay`` already); see the module doc."""
        ready = self.pub_state.get_subscription_count() >= self.min_subs
        if self.mode == "lockstep":
            # The start handshake: the controller confirmed the announced configuration
            # (which it only does once it holds a reference), and its own measurement
            # subscription is matched. A recorder alone also subscribes to the measurement,
            # and starting without the controller would lose t = 0.
            # The control topic must have as many readers as the measurement (this node in
            # the controller's place, and the same recorders): a recorder whose control
            # subscription is not yet discovered would miss the first commands. That is this
            # node's view of the graph; the controller confirms only once its own control
            # publisher is matched with as many (``control_readers`` in the run config), since
            # a reader discovered here may not be matched there yet (test_start_order: the
            # recorder missed the first control in 2 of ~15 runs under load).
            ready = (ready and self.controller_node is not None
                     and self._controller_subscribed()
                     and self.pub_meas.get_subscription_count() >= self.min_meas_subs
                     and self.count_publishers(TOPICS["control"]) > 0
                     and self.count_subscribers(TOPICS["control"]) >= self.min_meas_subs)
        if not ready:
            self.ready_since = None
            return False
        now = time.monotonic()
        if self.ready_since is None:
            self.ready_since = now
        if now - self.ready_since < self.start_delay:
            return False
        twins = self.twins(self.get_fully_qualified_name(), self.controller_node)
        if twins:
            self._end_run(2, f"more than one node named {' and '.join(twins)} in the graph "
                          "(two vehicles with the same namespace?): refusing to start")
        return twins == []

    def start(self) -> None:
        """Start the run: the t = 0 measurement and state."""
        self.started = True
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
        if self.controller_node is None:
            return True
        return any(f"{i.node_namespace.rstrip('/')}/{i.node_name}" == self.controller_node
                   for i in self.get_publishers_info_by_topic(TOPICS["control"]))

    def _controller_subscribed(self) -> bool:
        for info in self.get_subscriptions_info_by_topic(self.pub_meas.topic_name):
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if name == self.controller_node:
                return True
        return False

    def _announce(self) -> None:
        """The run configuration, latched: what a controller must agree with."""
        cfg = self.config
        mismatch = {k: v for k, v in dict(cfg.plant.mismatch).items() if v != 1.0}
        msg = String()
        msg.data = json.dumps({
            "control_period": cfg.control_period, "output_period": cfg.output_period,
            "mode": cfg.mode, "vehicle": cfg.vehicle.model_dump(mode="json"),
            "mismatch": mismatch, "duration": cfg.duration, "run_token": self.pairing.token,
            "control_readers": self.min_meas_subs if cfg.mode == "lockstep" else 0})
        self.pub_run_config.publish(msg)

    def _on_controller_ready(self, msg: String) -> None:
        try:
            data = json.loads(msg.data)
            node, ts = str(data["node"]), float(data["control_period"])
            token = int(data.get("run_token", 0))
        except (ValueError, KeyError, TypeError) as exc:
            self.get_logger().warning(clip(f"ignored a malformed controller confirmation: "
                                           f"{exc}"), throttle_duration_sec=1.0)
            return
        if cv.seconds_to_ns(ts) != self.ts_ns:
            return   # a controller that refused (it says why itself)
        if token != self.pairing.token:
            # another run's confirmation (an earlier run replayed, another vehicle's controller)
            self.get_logger().warning(clip(
                f"ignored a confirmation by {node} for another run (token {token}, this run "
                f"{self.pairing.token})"), throttle_duration_sec=1.0)
            return
        if self.controller_node is None:
            self.get_logger().info(f"controller {node} confirmed the configuration")
        self.controller_node = node
        self.pairing.pair(token)

    def _on_controller_lost(self) -> None:
        if not self.started or self.finished or self.controller_gone:
            return
        self.controller_gone = True
        if self.controller_stopped:
            self.get_logger().info("controller stopped (its final safe command arrived)")
            return
        self.get_logger().error(f"controller lost: {self.controller_node} no longer publishes "
                                "on /quad/control and no final safe command came (crashed or "
                                "killed?)")
        if self.mode == "lockstep" and self.on_timeout == "stop":
            self._end_run(3, "controller lost")

    def _on_control(self, data: bytes) -> None:
        try:
            msg = cv.control_from_cdr(data)
        except ConfigError as exc:
            self._reject_control(exc)
            return
        if (msg.stamp_ns, msg.sequence) == self.applied and not self.pairing.foreign(
                msg.run_token):
            self.repeats += 1     # the answer to a re-sent measurement, applied already
            return
        self._count_control_gaps(msg)
        if not self.paired_ok(self.guard, self.pairing, "control", msg.run_token, msg.stamp):
            return
        self.controller_stopped = msg.frame_id == SAFE_STOP_FRAME
        try:
            u = cv.control_values(msg)
        except ConfigError as exc:
            self._reject_control(exc)
            return
        stamp = msg.stamp_ns
        if self.mode == "lockstep" and self.awaiting_ns is None:
            if not self.controller_stopped and self.started and not self.finished:
                # nothing is awaited (e.g. a late answer after a timeout, a flood)
                self.guard.reject(Cause.NOT_AWAITED)
            return
        if not self.stamp_ok(self.guard, "control", stamp, self.sim.t_ns,
                             awaited_ns=self.awaiting_ns):
            return
        sent = self.sent_wall.pop(stamp, None)
        if sent is not None:
            self.latencies.append(time.monotonic() - sent)
        if self.mode == "realtime":
            self.u = u
            return
        self.awaiting_ns = None
        self.applied = (stamp, msg.sequence)
        self.u = u
        self._apply(u)

    def _reject_control(self, exc: Exception) -> None:
        self.rejected += 1
        if not self.quiet("control rejected"):
            self.get_logger().warning(clip(f"control rejected ({self.rejected} so far): {exc}"))

    def _count_control_gaps(self, msg: cv.cdr.Control) -> None:
        """Commands lost before this one, from its sender's sequence numbers."""
        partner = not self.pairing.foreign(msg.run_token)
        lost = self.control_gaps.observe(msg.run_token, msg.sequence, partner)
        if lost and not self.quiet("controls lost"):
            who = "the controller" if partner else f"a foreign sender (token {msg.run_token})"
            self.get_logger().warning(
                f"{lost} control(s) of {who} before number {msg.sequence} never arrived "
                f"({self.control_gaps.partner.missing} of the controller's, "
                f"{self.control_gaps.foreign_missing} of foreign senders so far)")

    def on_stop(self) -> None:
        gaps = self.control_gaps
        self.get_logger().info(f"control stamps: {self.guard.summary()}; control messages "
                               f"lost: {gaps.partner.missing} of the controller's, "
                               f"{gaps.foreign_missing} of foreign senders (sequence gaps; "
                               f"foreign numbers up to {gaps.foreign_numbered}); "
                               f"measurements re-sent: {self.resent_total}, repeated answers "
                               f"dropped: {self.repeats}")
        if self.latencies:
            lat = np.array(self.latencies) * 1e3
            self.get_logger().info(
                f"control latency over {lat.size} steps: p50 {np.median(lat):.3f} ms, "
                f"max {lat.max():.3f} ms; lockstep timeouts: {self.timeouts}; "
                f"rejected controls: {self.rejected}")


def main(args=None) -> int:
    return main_for(SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
