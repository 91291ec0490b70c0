"""The ROS parameters of the four nodes, as schema sections (ROS-free).

Each node's parameters are its own settings (mode, timeouts, ...) plus the shared sections of
the scenario schema (``vehicle``, ``plant``, ``sensor``, ``mpc``, ``estimator``,
``trajectory``), so the names, defaults, units and ranges of a params file, of ``--help`` and
of ``ros2 param describe`` all come from one declaration. :data:`NODES` lists them with the
parameters that may change at run time (all others are read-only).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import AfterValidator, model_validator

from quad_sim.config.base import Flag, Integer, Real, Schema, quantity
from quad_mpc.config.estimator import EstimatorSchema
from quad_mpc.config.mpc import MpcSchema
from quad_mpc.config.scenario import PlantSection, TrajectorySection
from quad_sim.config.sensor import SensorOutputs, StateIndex
from quad_sim.config.vehicle import VehicleSchema
from quad_mpc.topics import NAMES

Mode = Literal["lockstep", "realtime"]
_MODE = ("lockstep: simulated time advances when the control for the current instant has "
         "arrived (deterministic, as fast as possible); realtime: paced by the wall clock")


class SimNodeParams(Schema):
    """sim_node: the plant and its sensor."""

    mode: Mode = quantity("lockstep", _MODE)
    control_period: Real = quantity(0.02, "control period Ts (measurement rate); must equal "
                                    "the controller's mpc.Ts", "s", ge=1e-3, le=10.0)
    output_period: Real = quantity(0.01, "state and /clock publication grid; divides "
                                   "control_period", "s", ge=1e-4, le=10.0)
    duration: Real = quantity(0.0, "simulated run length; 0 = until stopped", "s", ge=0.0,
                              le=1e7)
    lockstep_timeout: Real = quantity(5.0, "wall time to wait for a control before "
                                      "on_timeout applies", "s", ge=0.01, le=3600.0)
    resend_period: Real = quantity(
        1.0, "lockstep: publish the awaited measurement again (same stamp and sequence number) "
        "after each such wall-time period without its control (a flood on the topic may have "
        "pushed it out of the controller's queue); 0 = never", "s", ge=0.0, le=3600.0)
    on_timeout: Literal["hold", "stop"] = quantity(
        "hold", "lockstep, no control in time: hold (the last input) or stop (end the run, "
        "exit code 3)")
    min_state_subscribers: Integer = quantity(
        0, "start only when /quad/state has this many subscribers (e.g. 1: the recorder)",
        "1", ge=0, le=100)
    min_measurement_subscribers: Integer = quantity(
        1, "lockstep: start only when /quad/measurement has this many subscribers (the "
        "confirmed controller is one; 2 = controller and recorder), and /quad/control as many "
        "(this node and the same recorders)", "1", ge=1, le=100)
    start_delay: Real = quantity(0.0, "wall time to wait once ready", "s", ge=0.0, le=60.0)
    start_timeout: Real = quantity(
        0.0, "wall time to wait for the start conditions before giving up (exit code 2, "
        "naming what is missing); 0 = forever. What is missing is logged every 5 s either way",
        "s", ge=0.0, le=86400.0)
    measurement_deadline: Real = quantity(
        0.0, "QoS deadline offered on /quad/measurement (0 = none); must be at most the "
        "controller's measurement_deadline", "s", ge=0.0, le=60.0)
    stamp_tolerance: Real = quantity(1.0, "how far a control's stamp may lie past the simulated "
                                     "time (further: refused as from the future)", "s",
                                     ge=1e-3, le=3600.0)
    publish_odom: Flag = quantity(True, "mirror the state as ENU nav_msgs/Odometry")
    publish_tf: Flag = quantity(True, "publish the vehicle's TF tree (map -> <vehicle>/odom on "
                                "/tf_static, <vehicle>/odom -> <vehicle>/base_link on /tf "
                                "on the mirror_period grid)")
    publish_markers: Flag = quantity(True, "publish the body and flown-path markers "
                                     "(visualization_msgs/MarkerArray on markers, latched)")
    mirror_period: Real = quantity(
        0.0, "grid of /clock, /quad/odom and /tf, derived from /quad/state (0 = every "
        "output_period point); a multiple of output_period that divides control_period or a "
        "multiple of control_period",
        "s", ge=0.0, le=10.0)
    seed: Integer = quantity(0, "seed of every random disturbance and of the sensor noise",
                             "1", ge=0, le=2 ** 31 - 1)
    vehicle: VehicleSchema = quantity(VehicleSchema(), "nominal vehicle (the controller's "
                                      "model; the plant applies plant.mismatch to it)")
    plant: PlantSection = quantity(PlantSection(), "the simulated plant")
    sensor: SensorOutputs = quantity(SensorOutputs(), "the sensor")

    @model_validator(mode="after")
    def _grid(self) -> "SimNodeParams":
        ts, out = round(self.control_period * 1e9), round(self.output_period * 1e9)
        if ts % out:
            raise ValueError(f"output_period ({self.output_period} s) must divide "
                             f"control_period ({self.control_period} s)")
        mirror = round(self.mirror_period * 1e9)
        if mirror and (mirror % out or (ts % mirror and mirror % ts)):
            raise ValueError(f"mirror_period ({self.mirror_period} s) must be a multiple of "
                             f"output_period ({self.output_period} s) that divides "
                             f"control_period ({self.control_period} s) or is a multiple of "
                             "it, or 0")
        return self


def _vehicle_names(names: tuple[str, ...]) -> tuple[str, ...]:
    from quad_mpc.topics import namespace

    seen: dict[str, str] = {}
    for name in names:
        ns = namespace(name)   # ValueError naming the rule
        if ns in seen:
            raise ValueError(f"vehicles {seen[ns]!r} and {name!r} have the same namespace "
                             f"{ns}: every vehicle needs its own name")
        seen[ns] = name
    return names


class FleetNodeParams(Schema):
    """fleet_node: one sim_node per vehicle on one clock."""

    vehicles: Annotated[tuple[str, ...], AfterValidator(_vehicle_names)] = quantity(
        ("uav1",), "the vehicles' names: vehicle v is a sim_node in namespace /v, its "
        "parameters the params file's /v/sim_node section (over /**)", min_length=1,
        max_length=100)


class MpcNodeParams(Schema):
    """mpc_node: the estimator and the MPC."""

    mode: Mode = quantity("lockstep", _MODE)
    controller: str = quantity(
        "mpc", "controller plugin by name (entry-point group quad_mpc.controllers; shipped: "
        "mpc, pid, lqr); its settings are the parameters <controller>.* (mpc: mpc.*); the "
        "control period is mpc.Ts for every controller", pattern=r"^[A-Za-z0-9_.-]*$")
    estimator_mode: Literal["kalman", "passthrough"] = quantity(
        "kalman", "kalman (from /quad/measurement) or passthrough (true state from "
        "/quad/state)")
    measured_indices: tuple[StateIndex, ...] = quantity(
        (0, 1, 2, 6, 7, 8), "state indices in /quad/measurement (sim_node sensor.indices)",
        "index", min_length=1)
    wait_for_reference: Flag = quantity(
        False, "lockstep: answer a measurement that comes before any reference only once one "
        "arrived (sim_node's start handshake already waits for the reference)")
    start_without_reference: Flag = quantity(
        False, "lockstep: confirm the simulator's configuration (which starts the run) before "
        "holding a reference; the vehicle then hovers until one arrives")
    reference_wait_timeout: Real = quantity(10.0, "longest wall wait for the reference "
                                            "before hovering", "s", ge=0.0, le=3600.0)
    state_timeout: Real = quantity(0.2, "realtime: measurement age limit", "s", ge=1e-3,
                                   le=60.0)
    reference_timeout: Real = quantity(0.5, "realtime: how long past its end a reference "
                                       "may be used", "s", ge=0.0, le=3600.0)
    measurement_deadline: Real = quantity(
        0.0, "realtime: QoS deadline requested on the measurement (0 = none); a miss means "
        "stale state at once. Publishers must offer <= this", "s", ge=0.0, le=60.0)
    stamp_tolerance: Real = quantity(1.0, "how far a stamp may lie past the last accepted one "
                                     "(lockstep) or the node clock (realtime)", "s", ge=1e-3,
                                     le=3600.0)
    publish_predicted_path: Flag = quantity(True, "publish the predicted path")
    predicted_path_period: Real = quantity(0.1, "least simulated time between predicted "
                                           "paths (viewers need ~10 Hz)", "s", ge=0.0,
                                           le=60.0)
    vehicle: VehicleSchema = quantity(VehicleSchema(), "nominal vehicle (the MPC's model); "
                                      "must equal sim_node's")
    mpc: MpcSchema = quantity(MpcSchema(), "the MPC (docs/controller.md)")
    estimator: EstimatorSchema = quantity(EstimatorSchema(), "the Kalman estimator")


class ReferenceTrajectory(TrajectorySection):
    """reference_node's trajectory selection: the type, its parameters, or a waypoint file."""

    params_yaml: str = quantity("", "alternative to trajectory.<key>: the type's parameters "
                                "as one YAML/JSON mapping text (e.g. in a params file)")
    file: str = quantity("", "waypoint YAML file for type waypoints (relative to the working "
                         "directory)")


class ReferenceNodeParams(Schema):
    """reference_node: the trajectory publisher."""

    trajectory: ReferenceTrajectory = quantity(ReferenceTrajectory(type="circle"),
                                               "the trajectory")
    sample_dt: Real = quantity(0.01, "grid step of the published samples", "s", ge=1e-4,
                               le=1.0)
    duration: Real = quantity(0.0, "trajectory time to publish; 0 = the trajectory's own "
                              "duration (default_duration if unbounded)", "s", ge=0.0, le=1e6)
    default_duration: Real = quantity(120.0, "published for unbounded trajectories when "
                                      "duration is 0", "s", ge=1e-3, le=1e6)
    start_time: Real = quantity(0.0, "ROS time of trajectory time zero; 0 = the run's start "
                                "(sim time 0 on the simulator's clock, else the node's start)",
                                "s", ge=0.0, le=1e10)
    switch_time: Real = quantity(-1.0, "trajectory time at which a run-time trajectory change "
                                 "takes effect; -1 = immediately", "s", ge=-1.0, le=1e7)
    setpoint_rate: Real = quantity(20.0, "rate of /quad/setpoint on the node clock; 0 = off",
                                   "Hz", ge=0.0, le=1000.0)


class RecorderNodeParams(Schema):
    """recorder_node: the MCAP recorder."""

    topics: tuple[str, ...] = quantity(
        tuple(NAMES.values()), "topics to record (resolved with the node's namespace and "
        "remappings: by default its vehicle's topics and /clock)", min_length=1)
    run_name: str = quantity("", "bag name under bags/ when output_dir is empty; default "
                             "run_YYYYmmdd_HHMMSS")
    output_dir: str = quantity("", "bag directory to create (must not exist or be empty); "
                               "default bags/<run_name>")
    compression: Literal["zstd", "lz4", "none"] = quantity("zstd", "MCAP chunk compression")
    flush_period: Real = quantity(0.1, "write the open chunk once its oldest message is this "
                                  "old (bounds what a SIGKILL loses)", "s", ge=0.01, le=3600.0)
    time_axis: Literal["sim", "receive"] = quantity(
        "sim", "MCAP log time: sim (the message's stamp, else the latest /clock) or receive "
               "(the wall-clock reception time, rosbag2's default)")
    chunk_size: Integer = quantity(1 << 20, "uncompressed chunk size", "bytes", ge=1024,
                                   le=1 << 30)
    run_config: str = quantity("", "YAML/JSON mapping describing the run, stored as MCAP "
                               "metadata 'run_config'")
    scenario_file: str = quantity("", "file attached to the bag (optional)")
    stop_after_idle: Real = quantity(0.0, "stop after this long without a message, once one "
                                     "arrived (latched ones and /diagnostics do not "
                                     "count); 0 = off", "s",
                                     ge=0.0, le=1e6)
    discovery_period: Real = quantity(0.5, "how often topics of unknown type are looked up",
                                      "s", ge=0.01, le=60.0)
    drain_timeout: Real = quantity(1.0, "on stop: longest time to take messages still queued",
                                   "s", ge=0.0, le=10.0)


class ViewerNodeParams(Schema):
    """viewer_node: the live view over the Foxglove WebSocket protocol."""

    host: str = quantity("127.0.0.1", "address the WebSocket server binds to; any other than "
                         "127.0.0.1 exposes the run to that network")
    port: Integer = quantity(8765, "TCP port of the WebSocket server; 0 = a free port (logged)",
                             ge=0, le=65535)
    vehicles: Annotated[tuple[str, ...], AfterValidator(_vehicle_names)] = quantity(
        (), "the vehicles shown (a fleet's names: vehicle v's topics are /v/...); empty = "
        "the vehicle of this node's namespace", max_length=100)
    vehicle: VehicleSchema = quantity(VehicleSchema(), "the vehicle drawn (arm length)")
    pose_period: Real = quantity(0.02, "simulated time between forwarded poses; 0 = every "
                                 "state", "s", ge=0.0, le=10.0)
    trail_spacing: Real = quantity(0.05, "minimum distance between flown-path points", "m",
                                   ge=0.0, le=100.0)
    trail_max_points: Integer = quantity(4000, "bound on the flown path's points (halved when "
                                         "reached)", ge=4, le=1_000_000)
    path_max_points: Integer = quantity(2000, "bound on the reference path's points "
                                        "(decimated evenly)", ge=2, le=1_000_000)
    refresh_period: Real = quantity(0.5, "wall time between re-sends of the body drawing, "
                                    "flown path and reference path (for clients that join "
                                    "late)", "s", ge=0.05, le=60.0)


@dataclass(frozen=True)
class NodeSpec:
    """A node's parameter schema, what may change at run time, and its topics."""

    schema: type[Schema]
    summary: str
    writable: tuple[str, ...] = ()
    publishes: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()


NODES: dict[str, NodeSpec] = {
    "sim_node": NodeSpec(
        SimNodeParams, "the nonlinear 6-DOF plant and its sensor; the run's clock",
        ("lockstep_timeout", "on_timeout", "publish_odom"),
        ("state", "measurement", "odom", "clock", "run_config", "tf", "tf_static", "markers"),
        ("control", "controller")),
    "fleet_node": NodeSpec(
        FleetNodeParams, "several vehicles on one simulated clock, in lockstep: one sim_node "
        "per vehicle namespace (each with its own topics, handshake and checks), advanced "
        "together", (), ("clock",), ()),
    "mpc_node": NodeSpec(
        MpcNodeParams, "Kalman estimator + linear MPC (OSQP)",
        ("wait_for_reference", "reference_wait_timeout", "state_timeout", "reference_timeout",
         "publish_predicted_path", "predicted_path_period", "mpc.", "!mpc.Ts", "estimator."),
        ("control", "status", "predicted_path", "controller", "markers"),
        ("measurement", "state", "reference", "run_config", "clock")),
    "reference_node": NodeSpec(
        ReferenceNodeParams, "publishes the reference trajectory (latched) and setpoints",
        ("trajectory.", "switch_time"), ("reference", "reference_path", "setpoint", "markers"),
        ("clock",)),
    "recorder_node": NodeSpec(
        RecorderNodeParams, "records the graph into a rosbag2-compatible MCAP bag", (),
        (), ("every topic of the topics parameter",)),
    "viewer_node": NodeSpec(
        ViewerNodeParams, "serves the run live over the Foxglove WebSocket protocol (one "
        "vehicle or every vehicle of a fleet)", (),
        (), ("state", "reference_path", "setpoint", "predicted_path", "control", "status")),
}
"""Node name -> its parameters and topics (roles of quad_mpc.topics.TOPICS)."""

__all__ = ["FleetNodeParams", "MpcNodeParams", "NODES", "NodeSpec", "RecorderNodeParams",
           "ReferenceNodeParams", "SimNodeParams", "ViewerNodeParams"]
