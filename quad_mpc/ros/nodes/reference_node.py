"""``reference_node``: publishes the reference trajectory for the controller and for viewers.

Topics (names from :data:`quad_mpc.ros.qos.TOPICS`):

``/quad/reference`` (quad_msgs/ReferenceTrajectory, :data:`~quad_mpc.ros.qos.LATCHED`)
    The selected trajectory sampled on a uniform grid (``sample_dt``), published once with
    TRANSIENT_LOCAL durability -- a controller or recorder that joins later still gets it --
    and republished (``revision`` + 1) whenever it changes, so the controller samples the whole
    horizon from data, deterministically, in lockstep.
``/quad/reference_path`` (nav_msgs/Path, ENU ``map`` frame, latched)
    The same samples for RViz, decimated to at most :data:`MAX_PATH_POSES` poses.
``/quad/setpoint`` (geometry_msgs/PoseStamped, ENU, ``setpoint_rate`` Hz on the node clock)
    The reference on the grid ``start_time + k / setpoint_rate`` of the node clock (the /clock
    time under ``use_sim_time``), stamped with its grid time and sampled from the published
    samples, i.e. exactly what the controller sees. Grid points a late timer missed are
    published when it fires, so a recording has all of them. On sim time the node takes
    ``/clock`` raw (not through rclpy's TimeSource) and publishes the setpoints at the ticks
    the timer would fire at, straight from the ``/clock`` that reaches them.

Run-time switching: setting ``trajectory.type``, ``trajectory.params_yaml`` or
``trajectory.file`` builds the new trajectory first; any configuration error refuses the change
with the reason and the published trajectory stays as it was. On success the node publishes a
new revision on the same grid whose samples are the old revision's before the switch time
``ts`` and the new trajectory from ``ts`` on, with the new trajectory's own time zero at ``ts``
(it starts from its beginning): sample k at t_k = t0 + k dt is ``old(t_k)`` if t_k < ts else
``new(t_k - ts)``; ``effective_time`` = ts. ``ts`` is ``switch_time`` if >= 0, else (-1) the
current node-clock time. Set several parameters together with SetParametersAtomically
(``AsyncParameterClient.set_parameters_atomically``): the plain SetParameters service and
``ros2 param set`` apply them one by one, so each must then be valid on its own (and each
makes its own revision). See docs/trajectories.md, section "reference_node".
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from quad_msgs.msg import ReferenceTrajectory
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock_type import ClockType
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from quad_mpc.config.nodes import ReferenceNodeParams
from quad_mpc.config.params import unflatten
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.health import ReferenceHealth   # /diagnostics
from quad_mpc.ros.markers import NS_REFERENCE, PathMarkers
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import NAMES as TOPICS   # relative: resolved in the node's namespace

#: Most setpoints one late timer call publishes to fill the grid points it missed: as many as
#: the writer's history holds (qos.DATA), 100 s at 20 Hz. (100 left gaps when a lockstep run at
#: 72x real time starved this node for more than 5 simulated seconds.)
MAX_SETPOINT_CATCH_UP = 2000
from quad_mpc.trajectories import (TRAJECTORY_TYPES, SampledTrajectory, Trajectory,
                                   make_trajectory)
from quad_mpc.trajectories.switching import published_span, sample_reference, splice
from quad_sim.errors import ConfigError

MAX_PATH_POSES = 2000
"""Most poses in /quad/reference_path (RViz stays responsive; the grid itself is not cut)."""

TRAJECTORY_KEYS = ("trajectory.type", "trajectory.params_yaml", "trajectory.file")
"""Parameters that select the trajectory, beside the type's own ``trajectory.<key>``; changing
any ``trajectory.*`` parameter publishes a new revision."""


# ============================================================================ ROS-free helpers
def parse_params_yaml(text: str) -> dict[str, Any]:
    """``trajectory.params_yaml`` -> parameter mapping of the trajectory type.

    Empty text (or ``null``) means all defaults. The mapping must not hold ``type`` (that is
    ``trajectory.type``).

    Raises
    ------
    ConfigError
        Invalid YAML, not a mapping, or a ``type`` key.
    """
    try:
        data = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"trajectory.params_yaml is not valid YAML/JSON: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("trajectory.params_yaml must be a YAML/JSON mapping such as "
                          f"'{{radius: 2.0, omega: 0.2}}', got {text!r}")
    if "type" in data:
        raise ConfigError("trajectory.params_yaml must not contain 'type'; set the "
                          "trajectory.type parameter instead")
    return data


def build_spec(kind: str, params_yaml: str, file: str) -> dict[str, Any]:
    """The :func:`make_trajectory` spec selected by the three ``trajectory.*`` parameters.

    ``file`` (a waypoint YAML path, relative to the working directory) is used by type
    ``waypoints`` only and ignored by the others; an empty string means unset.
    """
    if not kind:
        raise ConfigError(f"trajectory.type is empty; known types: {sorted(TRAJECTORY_TYPES)}")
    spec: dict[str, Any] = {"type": kind, **parse_params_yaml(params_yaml)}
    if kind == "waypoints" and file:
        if "file" in spec or "waypoints" in spec:
            raise ConfigError("give the waypoints either as trajectory.file or inside "
                              "trajectory.params_yaml ('file' or 'waypoints'), not both")
        spec["file"] = file
    return spec


def decimation_indices(n: int, max_points: int = MAX_PATH_POSES) -> np.ndarray:
    """Row indices 0, s, 2s, ... plus the last row, at most ``max_points`` (>= 2) of them."""
    if n <= max_points:
        return np.arange(n)
    step = int(math.ceil((n - 1) / (max_points - 2)))
    idx = np.arange(0, n, step)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def spec_yaml(traj: Trajectory) -> str:
    """``traj.to_spec()`` as YAML (``make_trajectory(yaml.safe_load(...))`` rebuilds it)."""
    return yaml.safe_dump(traj.to_spec(), sort_keys=False, default_flow_style=None)


# ============================================================================ node
class ReferenceNode(QuadNode):
    """Publishes the reference (latched, revisioned), its ENU path and the current setpoint."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("reference_node", **kwargs)
        cfg = self.declare_schema()
        self.sample_dt, self.duration = cfg.sample_dt, cfg.duration
        self.default_duration, start_time = cfg.default_duration, cfg.start_time
        rate = cfg.setpoint_rate
        self.switch_time = self._check_switch_time(cfg.switch_time)

        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        if start_time == 0.0 and not use_sim_time:
            # Wall-clock run: trajectory time zero 'now', not at the 1970 epoch.
            self.start_ns = self.get_clock().now().nanoseconds
        else:
            self.start_ns = cv.seconds_to_ns(start_time)

        traj = self._build(self._current_spec({}))
        self.active_traj = traj
        self.sampled = sample_reference(traj, self.sample_dt, self._span(traj))
        self.revision = 0
        self._pending: tuple[Trajectory, SampledTrajectory, float] | None = None

        self.pub_ref = self.create_publisher(ReferenceTrajectory, TOPICS["reference"], LATCHED)
        self.pub_path = self.create_publisher(Path, TOPICS["reference_path"], LATCHED)
        self.pub_setpoint = self.create_publisher(PoseStamped, TOPICS["setpoint"], DATA)
        self.diagnose("reference", ReferenceHealth(self))
        self.pub_markers = PathMarkers(self, NS_REFERENCE)
        self._publish(effective_time=0.0)
        # Registered after the declarations: declare_parameter also runs these callbacks.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.setpoint_period_ns = cv.seconds_to_ns(1.0 / rate) if rate > 0.0 else 0
        self.next_setpoint_ns: int | None = None
        # On sim time the setpoints are published from a raw /clock subscription at the
        # ticks a timer on the node clock would have fired at (see _on_clock).
        self.setpoint_due_ns = self.setpoint_period_ns
        clock_driven = use_sim_time and self._take_clock_raw()
        if rate > 0.0 and not clock_driven:
            self.create_timer(1.0 / rate, self._publish_setpoint)

    # ------------------------------------------------------------------ sim time
    def _take_clock_raw(self) -> bool:
        """Take /clock raw instead of through rclpy's TimeSource.

        Why: in a lockstep run /clock comes once per control step, and rclpy builds each one
        as a message object, sets the clock from it and re-arms a timer on the ROS clock at
        every jump; that cost this node about 0.5 ms of CPU per step at 50 Hz, for 0.4
        setpoints per step (bench_lockstep). Here the bytes set the node clock and the
        setpoints due are published at once. Returns False (and changes nothing) if rclpy
        holds no /clock subscription to replace (its TimeSource internals changed).
        """
        source = getattr(self, "_time_source", None)
        sub = getattr(source, "_clock_sub", None)
        if sub is None:
            return False
        qos = sub.qos_profile
        self.destroy_subscription(sub)
        source._clock_sub = None
        self.create_subscription(Clock, "/clock", self._on_clock, qos, raw=True)
        return True

    def _on_clock(self, data: bytes) -> None:
        try:
            now_ns = cv.clock_from_cdr(data)
        except ConfigError as exc:
            self.get_logger().warning(f"ignored a malformed /clock: {exc}",
                                      throttle_duration_sec=1.0)
            return
        self.get_clock().set_ros_time_override(Time(nanoseconds=now_ns,
                                                    clock_type=ClockType.ROS_TIME))
        period = self.setpoint_period_ns
        if period and now_ns >= self.setpoint_due_ns:
            # A timer of this period created at clock 0 fires at its first tick <= now and
            # then waits for the next one after now (missed ticks are skipped, as rcl does).
            self._publish_setpoint()
            self.setpoint_due_ns = (now_ns // period + 1) * period
        elif period and now_ns < self.setpoint_due_ns - period:
            self.setpoint_due_ns = (now_ns // period + 1) * period   # the clock went back

    # ------------------------------------------------------------------ building
    def _current_spec(self, changes: dict[str, Any]) -> dict[str, Any]:
        value = {name: p.value for name, p in self._parameters.items()
                 if name.startswith("trajectory.")}
        value.update({k: v for k, v in changes.items() if k.startswith("trajectory.")})
        spec = build_spec(value.pop("trajectory.type"), value.pop("trajectory.params_yaml"),
                          value.pop("trajectory.file"))
        nested = unflatten(value, ReferenceNodeParams, "trajectory.")
        both = sorted(set(nested) & set(spec))
        if both:
            raise ConfigError(f"trajectory parameter(s) {both} given both as trajectory.<key> "
                              "and inside trajectory.params_yaml; give each once")
        return {**spec, **nested}

    @staticmethod
    def _build(spec: dict[str, Any]) -> Trajectory:
        try:
            return make_trajectory(spec)
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:   # e.g. a mapping where a number belongs
            raise ConfigError(f"bad parameters for trajectory type {spec.get('type')!r}: "
                              f"{exc}") from None

    def _span(self, traj: Trajectory) -> float:
        return published_span(traj, self.duration, self.default_duration)

    @staticmethod
    def _check_switch_time(value: float) -> float:
        if value != -1.0 and not value >= 0.0:
            raise ConfigError(f"switch_time must be -1 (immediately) or >= 0 s, got {value}")
        return float(value)

    def trajectory_time(self) -> float:
        """Current trajectory time [s]: node-clock time minus the start time."""
        return (self.get_clock().now().nanoseconds - self.start_ns) * 1e-9

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate a change; a trajectory change is built here and published after it."""
        self._pending = None
        changes = {p.name: p.value for p in params}
        try:
            switch_time = self._check_switch_time(changes.get("switch_time", self.switch_time))
        except ConfigError as exc:
            return self.refuse(str(exc))
        if not any(name.startswith("trajectory.") for name in changes):
            return SetParametersResult(successful=True)
        try:
            traj = self._build(self._current_spec(changes))
            ts = switch_time if switch_time >= 0.0 else self.trajectory_time()
            sampled = splice(self.sampled, traj, ts, self._span(traj))
        except ConfigError as exc:
            return self.refuse(f"trajectory change refused, keeping {self.active_traj.name!r} "
                               f"(revision {self.revision}): {exc}")
        self._pending = (traj, sampled, ts)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params) -> None:
        for p in params:
            if p.name == "switch_time":
                self.switch_time = float(p.value)
        if self._pending is None:
            return
        traj, sampled, ts = self._pending
        self._pending = None
        now = self.trajectory_time()
        if ts < now:
            self.get_logger().warning(
                f"switch time {ts:.3f} s is in the past (now {now:.3f} s): the reference "
                "between them changes retroactively")
        self.active_traj, self.sampled = traj, sampled
        self.revision += 1
        self._publish(effective_time=ts)

    # ------------------------------------------------------------------ publishing
    def _publish(self, effective_time: float) -> None:
        s = self.sampled
        self.pub_ref.publish(cv.reference_to_msg(
            s, self.start_ns, revision=self.revision, effective_time=effective_time,
            name=self.active_traj.name, spec_yaml=spec_yaml(self.active_traj)))
        idx = decimation_indices(len(s))
        stamps = [self.start_ns + cv.seconds_to_ns(t) for t in s.times[idx]]
        self.pub_path.publish(cv.path_enu(s.positions[idx], s.yaws[idx], stamps,
                                          self.get_clock().now().nanoseconds))
        self.pub_markers.publish_path(s.positions[idx])
        self.get_logger().info(
            f"reference revision {self.revision}: {self.active_traj.name!r}, {len(s)} samples "
            f"(t {s.t0:g}..{s.t0 + s.duration:g} s, dt {s.dt:g} s), effective from "
            f"{effective_time:g} s, start time {self.start_ns * 1e-9:.3f} s")

    def _publish_setpoint(self) -> None:
        """Setpoints on the grid start_time + k / setpoint_rate, each stamped with its grid
        time and sampled there. A timer that fires late (a starved node, /clock advancing in
        jumps in a fast lockstep run) publishes the grid points it missed, at most
        MAX_SETPOINT_CATCH_UP, so a recording holds every one of them."""
        now_ns = self.get_clock().now().nanoseconds
        period = self.setpoint_period_ns
        latest = now_ns - (now_ns - self.start_ns) % period      # last grid point <= now
        nxt = self.next_setpoint_ns
        if nxt is None or nxt > latest + period:                  # first call, or clock reset
            nxt = latest
        nxt = max(nxt, latest - (MAX_SETPOINT_CATCH_UP - 1) * period)
        for stamp in range(nxt, latest + 1, period):
            sample = self.sampled.sample((stamp - self.start_ns) * 1e-9)
            self.pub_setpoint.publish(cv.pose_stamped_enu_cdr(sample.position, sample.yaw,
                                                              stamp))
        self.next_setpoint_ns = max(nxt, latest + period)


def main(args=None) -> int:
    return main_for(ReferenceNode, args)


if __name__ == "__main__":
    sys.exit(main())
