"""``sim_node``: the nonlinear 6-DOF plant (quad_sim.Plant) and its sensor on the ROS graph.

Publishes ``/quad/state`` (true state, quad_msgs/QuadState) and ``/clock`` on a fine grid
(``output_period``), ``/quad/odom`` (ENU mirror) and ``/quad/measurement`` (noisy sensor output,
at every control instant); subscribes to ``/quad/control``.

Modes (parameter ``mode``, read-only):

lockstep (default)
    Simulated time advances only when the control answering the current control instant has
    arrived (its header.stamp equals the measurement's). A run is deterministic and runs as
    fast as the nodes allow. If no matching control arrives within ``lockstep_timeout`` wall
    seconds, the simulator logs it and either holds the last applied input for one control
    period (``on_timeout: hold``; hover thrust if there was none) or ends the run with exit
    code 3 (``on_timeout: stop``). It never hangs. A controller that disappears from the graph
    without its final safe command (crashed or killed: /quad/control loses its last publisher)
    ends the run at once with ``on_timeout: stop``, instead of after the timeout.
realtime
    A wall-clock timer advances the plant by ``output_period`` per tick with the latest control;
    late controls are applied when they arrive and their latency (wall time from measurement to
    control) is logged at shutdown. A silent controller means the last input is held
    (hover thrust before the first control).

Time integrity (:mod:`quad_mpc.stamps`): a well-formed control whose stamp is negative, a
duplicate of or older than the last applied one, or more than ``stamp_tolerance`` past the
simulated time is rejected before it reaches the plant; in lockstep so is one whose stamp is not
the awaited control instant (``not_awaited``: e.g. a late answer after a timeout). Rejections
are counted per cause, logged (throttled, <= 1 KB) and listed in the stop summary, with the
control samples the middleware reported lost (QoS message-lost events).

The run ends at ``duration`` simulated seconds (0 = run until stopped): the node waits until
subscribers acknowledged every message, then exits with code 0. If the vehicle leaves the
model's validity (pitch at +-90 deg, non-finite state) the run ends with exit code 4 and the
reason is logged.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import yaml
from rclpy.duration import Duration
from nav_msgs.msg import Odometry
from quad_msgs.msg import ControlInput, Measurement, QuadState
from rosgraph_msgs.msg import Clock

from quad_mpc.ros import conversions as cv
from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.ros.qos import DATA, with_deadline
from quad_mpc.stamps import Cause, StampGuard
from quad_mpc.topics import TOPICS
from quad_sim.dynamics import hover_input
from quad_sim.errors import ConfigError
from quad_sim.params import VEHICLE_DOCS, VehicleParams
from quad_sim.plant import Plant
from quad_sim.sensor import Sensor
from quad_sim.simulator import GridPoint, Simulator
from quad_sim.simulator import Measurement as SimMeasurement

MISMATCH = ("mass", "inertia", "kf", "km", "drag")


def _yaml_list(name: str, text: str) -> list:
    try:
        data = yaml.safe_load(text) if text.strip() else []
    except yaml.YAMLError as exc:
        raise ConfigError(f"{name}: invalid YAML: {exc}") from None
    if data is None:
        return []
    if not isinstance(data, list):
        raise ConfigError(f"{name} must be a YAML list of mappings, got {text!r}")
    return data


class SimNode(QuadNode):
    """Holds a :class:`quad_sim.plant.Plant` and a :class:`quad_sim.sensor.Sensor`."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        d = self.declare
        self.mode = d("mode", "lockstep", "lockstep | realtime", read_only=True,
                      constraints="lockstep or realtime")
        ts = d("control_period", 0.02, "control period Ts [s] (measurement rate)",
               read_only=True, low=1e-3, high=10.0)
        out = d("output_period", 0.01, "state/clock publication grid [s]; divides Ts",
                read_only=True, low=1e-3, high=10.0)
        self.duration = d("duration", 0.0, "simulated run length [s]; 0 = until stopped",
                          read_only=True, low=0.0, high=1e7)
        self.timeout = d("lockstep_timeout", 5.0, "wall seconds to wait for a control",
                         low=0.01, high=3600.0)
        self.on_timeout = d("on_timeout", "hold", "hold (last input) | stop (end the run)",
                            constraints="hold or stop")
        self.min_subs = d("min_state_subscribers", 0,
                          "start only when /quad/state has this many subscribers (recorder)",
                          read_only=True, low=0, high=100)
        self.min_meas_subs = d("min_measurement_subscribers", 1,
                               "lockstep: start only when /quad/measurement has this many "
                               "subscribers (controller, recorder)", read_only=True, low=1,
                               high=100)
        self.start_delay = d("start_delay", 0.0, "wall seconds to wait once ready",
                             read_only=True, low=0.0, high=60.0)
        deadline = d("measurement_deadline", 0.0,
                     "QoS deadline offered on /quad/measurement [s] (0 = none); realtime runs "
                     "with a controller that requests one (mpc_node measurement_deadline) "
                     "must offer one at most as long", read_only=True, low=0.0, high=60.0)
        self.publish_odom = d("publish_odom", True, "mirror the state as ENU nav_msgs/Odometry")
        seed = d("seed", 0, "seed of every random disturbance and the sensor noise",
                 read_only=True, low=0, high=2 ** 31 - 1)
        vehicle = self.declare_dataclass("vehicle.", VehicleParams(), VEHICLE_DOCS)
        mismatch = {k: d(f"mismatch.{k}", 1.0, f"true/nominal factor on {k}", read_only=True,
                         low=1e-3, high=1e3) for k in MISMATCH}
        dt_int = d("plant.dt_internal", 1e-3, "RK4 step [s]", read_only=True, low=1e-5,
                   high=0.1)
        x0 = d("plant.initial_state", [0.0] * 12, "initial state (x..r), NED/FRD, SI",
               read_only=True)
        dist = d("plant.input_disturbances", "[]",
                 "YAML list of input disturbances, e.g. [{kind: constant, value: [0.1,0.1,0.1,"
                 "0.1]}] (kinds: constant, step, white, sine)", read_only=True)
        ext = d("plant.external", "[]",
                "YAML list of external force/torque specs (wind), see quad_sim.disturbances",
                read_only=True)
        indices = d("sensor.indices", [0, 1, 2, 6, 7, 8], "measured state indices (0..11)",
                    read_only=True)
        noise = d("sensor.noise_std", [0.0], "noise std per measured index (one value = all)",
                  read_only=True)

        if self.mode not in ("lockstep", "realtime"):
            raise ConfigError(f"mode must be 'lockstep' or 'realtime', got {self.mode!r}")
        if self.on_timeout not in ("hold", "stop"):
            raise ConfigError(f"on_timeout must be 'hold' or 'stop', got {self.on_timeout!r}")
        nominal = VehicleParams.from_mapping(vehicle)
        plant = Plant(nominal.scaled(**mismatch), dt_internal=dt_int,
                      input_disturbances=_yaml_list("plant.input_disturbances", dist),
                      external=_yaml_list("plant.external", ext), seed=seed)
        noise = noise[0] if len(noise) == 1 else list(noise)
        sensor = Sensor(indices=tuple(indices), noise_std=noise, seed=seed)
        self.sim = Simulator(plant, sensor, x0, cv.seconds_to_ns(ts), cv.seconds_to_ns(out),
                             duration_ns=cv.seconds_to_ns(self.duration))
        self.hover = hover_input(nominal)

        self.u = None                 # input being applied
        self.awaiting_ns = None       # stamp of the measurement waiting for its control
        self.sent_wall = {}           # stamp -> wall time the measurement was sent (latency)
        self.latencies = []
        self.started = False
        self.ready_since = None
        self.timeouts = 0
        self.rejected = 0
        self.controller_stopped = False   # its final safe command arrived
        self.guard = StampGuard(cv.seconds_to_ns(d("stamp_tolerance", 1.0, "how far a control's stamp may lie past the simulated time [s]", read_only=True, low=1e-3, high=3600.0)))  # noqa: E501

        self.pub_state = self.create_publisher(QuadState, TOPICS["state"], DATA)
        self.pub_meas = self.create_publisher(Measurement, TOPICS["measurement"],
                                              with_deadline(DATA, deadline))
        self.pub_odom = self.create_publisher(Odometry, TOPICS["odom"], DATA)
        self.pub_clock = self.create_publisher(Clock, TOPICS["clock"], DATA)
        self.create_subscription(ControlInput, TOPICS["control"], self._on_control, DATA,
                                 event_callbacks=self.watch(TOPICS["control"],
                                                            self._on_controller_lost))
        period = out if self.mode == "realtime" else 0.005
        self.timer = self.create_timer(period, self._tick)
        self.get_logger().info(
            f"sim_node ready: mode={self.mode} Ts={ts} s output={out} s duration="
            f"{self.duration or 'unbounded'} s, waiting for a controller")

    # ------------------------------------------------------------------ publishing
    def _publish_grid(self, points: list[GridPoint]) -> None:
        """/clock, /quad/state and /quad/odom for each output-grid point."""
        for p in points:
            clock = Clock()
            clock.clock = cv.ns_to_time(p.t_ns)
            self.pub_clock.publish(clock)
            self.pub_state.publish(cv.state_to_msg(p.x, p.t_ns, p.rotor_speeds))
            if self.publish_odom:
                self.pub_odom.publish(cv.state_to_odometry(p.x, p.t_ns))

    def _publish_measurement(self, m: SimMeasurement) -> None:
        """The sensor output at a control instant."""
        if len(self.sent_wall) > 1000:   # unanswered instants (realtime, silent control)
            self.sent_wall.clear()
        self.sent_wall[m.t_ns] = time.monotonic()
        self.pub_meas.publish(cv.measurement_to_msg(self.sim.sensor.indices, m.y, m.t_ns))
        self.awaiting_ns = m.t_ns if self.mode == "lockstep" else None

    def _end_run(self, code: int, why: str) -> None:
        self.awaiting_ns = None
        self.timer.cancel()
        for pub in (self.pub_state, self.pub_meas, self.pub_clock, self.pub_odom):
            # Lossless hand-over to the recorder before exiting.
            pub.wait_for_all_acked(Duration(seconds=2.0))
        log = self.get_logger().info if code == 0 else self.get_logger().error
        log(f"run ended at t={self.sim.t_ns * 1e-9:.3f} s: {why}")
        self.exit_code = code
        self.finished = True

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
            if waited > self.timeout:
                self.timeouts += 1
                self.get_logger().warning(
                    f"no control for t={self.awaiting_ns * 1e-9:.3f} s within "
                    f"{self.timeout} s (timeout #{self.timeouts}): {self.on_timeout}")
                if self.on_timeout == "stop":
                    self._end_run(3, "controller silent (lockstep timeout)")
                    return
                self.awaiting_ns = None
                self._advance(self.hover if self.u is None else self.u)

    def _maybe_start(self) -> None:
        ready = self.pub_state.get_subscription_count() >= self.min_subs
        if self.mode == "lockstep":
            # The controller itself must be there: a recorder alone also subscribes to the
            # measurement, and starting without the controller would lose t = 0.
            ready = (ready and self.pub_meas.get_subscription_count() >= self.min_meas_subs
                     and self.count_publishers(TOPICS["control"]) > 0)
        if not ready:
            self.ready_since = None
            return
        now = time.monotonic()
        if self.ready_since is None:
            self.ready_since = now
        if now - self.ready_since < self.start_delay:
            return
        self.started = True
        self.get_logger().info("controller connected: starting the run")
        self._publish_measurement(self.sim.measure())
        self._publish_grid([self.sim.current()])

    def _on_controller_lost(self) -> None:
        if not self.started or self.finished:
            return
        if self.controller_stopped:
            self.get_logger().info("controller stopped (its final safe command arrived)")
            return
        self.get_logger().error("controller lost: /quad/control has no publisher left and no "
                                "final safe command came (crashed or killed?)")
        if self.mode == "lockstep" and self.on_timeout == "stop":
            self._end_run(3, "controller lost")

    def _on_control(self, msg: ControlInput) -> None:
        self.controller_stopped = msg.header.frame_id == SAFE_STOP_FRAME
        try:
            u = cv.msg_to_control(msg)
        except ConfigError as exc:
            self.rejected += 1
            self.get_logger().warning(f"control rejected ({self.rejected} so far): {exc}",
                                      throttle_duration_sec=1.0)
            return
        stamp = cv.time_to_ns(msg.header.stamp)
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
        self.u = u
        self._advance(u)

    def on_stop(self) -> None:
        self.get_logger().info(f"control stamps: {self.guard.summary()}; control messages "
                               f"lost: {sum(self.lost.values())}")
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
