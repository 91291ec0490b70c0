"""``fleet_node``: several vehicles in one graph, on one simulated clock, in lockstep.

One process holds one :class:`~quad_mpc.ros.nodes.sim_node.SimNode` per name of ``vehicles``,
each in its namespace ``/<name>`` (topics ``/<name>/state``, ``/<name>/measurement``, ...) with
its own parameters (the params file's ``/<name>/sim_node`` section, over ``/**``), simulator,
start handshake, stamp checks, lockstep timeout and controller watch: each vehicle is the
sim_node it would be alone, and its own mpc_node and reference_node run in its namespace
(``-r __ns:=/<name>``). This node publishes the one ``/clock`` and makes the vehicles one run:

- start: every vehicle starts at t = 0 at the same moment, once each is ready by its own rules
  (its controller confirmed its configuration, the subscribers are there, ``start_delay``);
- advance: the vehicles step from t_k to t_{k+1} together, once the control of every running
  vehicle for t_k is in (or its lockstep timeout applied); then ``/clock`` runs over the step's
  output grid. Each vehicle's simulator sees exactly its solo run's inputs, so each vehicle's
  numbers are its solo run's, bit for bit, and the run is deterministic;
- end: a vehicle whose run ends (duration, exit code 3 controller silent or lost, 4 model
  validity) stops taking part; the others go on. The node exits when every vehicle has ended,
  with the largest of their exit codes. A vehicle that refuses to start (e.g. exit code 2: its
  name or its controller's is twice in the graph) ends the run before it starts.

The vehicles must agree on what one clock needs (lockstep mode, control period, output period,
duration); otherwise, or for a bad or repeated vehicle name, the node exits with code 2 and one
line before anything starts. Do not remap ``__ns`` for this process (the vehicles' namespaces
are their names; a remap would put them all in one namespace, which is refused).

Why one process with one sim_node per vehicle: the per-vehicle rules (handshake, stamps,
timeouts) exist once, in SimNode; the barrier between vehicles is a function call instead of
DDS round trips through a separate clock master; and each vehicle keeps its own
:class:`quad_sim.simulator.Simulator`, so its disturbances, mismatch and sensor are the solo
run's. The batch plant (quad_sim.batch) would integrate the vehicles in one numpy call, but
has none of the disturbances or the sensor, and the plant is not the cost of a lockstep step
(the DDS round trips are; docs/architecture.md).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.ros.nodes.sim_node import SimNode
from quad_mpc.ros.qos import DATA
from quad_mpc.topics import NAMES, namespace
from quad_sim.errors import ConfigError

#: What every vehicle of a fleet must share (one clock).
SHARED = ("mode", "control_period", "output_period", "duration")


class FleetNode(QuadNode):
    """The clock master of a fleet: see the module docstring."""

    sim_time_default = False   # the simulator is the clock

    def __init__(self) -> None:
        from quad_mpc.config.nodes import NODES
        from quad_mpc.config.params import flatten

        # Every node of the process gets a -p: the vehicles' parameters are not ours to refuse.
        sim_params = tuple(p.name for p in flatten(NODES["sim_node"].schema))
        super().__init__("fleet_node", foreign=sim_params, namespace="/")
        cfg = self.declare_schema()
        for name in cfg.vehicles:
            ns = namespace(name)
            try:
                vehicle = SimNode(fleet=self, namespace=ns, foreign=("vehicles",))
            except ConfigError as exc:
                raise ConfigError(f"{ns}/sim_node: {exc}") from None
            self.companions.append(vehicle)
            if vehicle.get_namespace() != ns:
                raise ConfigError(f"vehicle {name!r} is in namespace {vehicle.get_namespace()}"
                                  f", not {ns}: do not remap __ns of fleet_node")
        self.vehicles: list[SimNode] = list(self.companions)
        self._check_shared()
        self.out_ns = self.vehicles[0].sim.out_ns
        self.pub_clock = self.create_publisher(Clock, NAMES["clock"], DATA)
        self.inputs: dict[SimNode, np.ndarray] = {}
        self.t_ns = 0                 # the last /clock published
        self.started = False
        self._stepping = False
        self.timer = self.create_timer(0.005, self._maybe_start)
        self.get_logger().info(
            f"fleet of {len(self.vehicles)}: {', '.join(v.get_namespace() for v in self.vehicles)}"
            f"; waiting for every vehicle's controller to confirm its configuration")

    def _check_shared(self) -> None:
        first = self.vehicles[0]
        for v in self.vehicles:
            if v.mode != "lockstep":
                raise ConfigError(f"{v.get_fully_qualified_name()}: mode {v.mode!r}; the "
                                  "vehicles of a fleet run in lockstep")
            for key in SHARED:
                mine, theirs = getattr(v.config, key), getattr(first.config, key)
                if mine != theirs:
                    raise ConfigError(
                        f"{key}: {v.get_fully_qualified_name()} has {mine}, "
                        f"{first.get_fully_qualified_name()} {theirs} (the vehicles of a fleet "
                        "share one clock: give them the same value, e.g. in /**)")

    # ------------------------------------------------------------------ start
    def _maybe_start(self) -> None:
        if self.started or self.finished:
            return
        ended = [v for v in self.vehicles if v.finished]
        if ended:   # a vehicle refused the run before it started: nothing starts
            self.get_logger().error(f"{ended[0].get_fully_qualified_name()} ended before the "
                                    "start: the fleet's run does not start")
            self._finish()
            return
        ready = [v.ready() for v in self.vehicles]   # each keeps its own start_delay
        if not all(ready) or any(v.finished for v in self.vehicles):
            return
        self.started = True
        self.timer.cancel()
        self.get_logger().info("every vehicle is ready: starting the run")
        for v in self.vehicles:
            v.start()
        self._publish_clock([0])

    # ------------------------------------------------------------------ lockstep
    def submit(self, vehicle: SimNode, u: np.ndarray) -> None:
        """``vehicle``'s input for the awaited control instant: the fleet advances once every
        running vehicle's is in."""
        self.inputs[vehicle] = u
        self._step()

    def vehicle_ended(self, vehicle: SimNode) -> None:
        """``vehicle``'s run ended: the others go on without it (or the fleet ends)."""
        self.inputs.pop(vehicle, None)
        if self.started:
            self._step()

    def _step(self) -> None:
        if self._stepping or not self.started or self.finished:
            return
        running = [v for v in self.vehicles if not v.finished]
        if running and all(v in self.inputs for v in running):
            self._stepping = True    # a vehicle ending inside its advance must not re-enter
            try:
                inputs, self.inputs = self.inputs, {}
                for v in running:
                    v.advance(inputs[v])
                end = max(v.sim.t_ns for v in running)
                self._publish_clock(range(self.t_ns + self.out_ns, end + 1, self.out_ns))
            finally:
                self._stepping = False
        if all(v.finished for v in self.vehicles):
            self._finish()

    def _publish_clock(self, times) -> None:
        for t_ns in times:
            clock = Clock()
            clock.clock = cv.ns_to_time(t_ns)
            self.pub_clock.publish(clock)
            self.t_ns = t_ns

    def _finish(self) -> None:
        if self.finished:
            return
        self.pub_clock.wait_for_all_acked(Duration(seconds=2.0))
        codes = {v.get_namespace(): v.exit_code for v in self.vehicles}
        self.exit_code = max(codes.values())
        log = self.get_logger().info if self.exit_code == 0 else self.get_logger().error
        log(f"fleet run ended at t={self.t_ns * 1e-9:.3f} s; exit codes {codes}")
        self.finished = True


def main(args=None) -> int:
    return main_for(FleetNode, args)


if __name__ == "__main__":
    sys.exit(main())
