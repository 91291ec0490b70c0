"""``viewer_node``: the run served live over the Foxglove WebSocket protocol (foxglove-sdk).

Off unless started. Subscribes best effort (:data:`quad_mpc.ros.qos.VIEW`) to the vehicle's
state, controls, controller status, setpoint and predicted path, and to the latched reference
path, and serves on ``ws://<host>:<port>`` (default ``ws://127.0.0.1:8765``; the channels are
:data:`quad_mpc.viewer.scene.CHANNELS`). The vehicle is the one of the node's namespace
(default ``/quad``), or, with ``vehicles`` (e.g. a fleet's ``[uav1, uav2, uav3]``), every one
of them: each with its own channels (:func:`quad_mpc.viewer.scene.channels` of its namespace)
and body frame ``<vehicle>/base_link``, on one ``/tf`` channel and one simulated time:

- ``/tf``: the body pose as the transform ``map`` -> ``base_link`` (ENU world, FLU body);
- the vehicle's arms and rotors as a scene entity locked to ``base_link`` (from
  ``vehicle.arm_length``), the flown path (decimated), the reference and predicted paths;
- plots: body pose, setpoint, controls (u1..u4) and solver time (JSON).

Messages carry their simulated time (log time and stamps), and the server broadcasts the
simulated time, so Foxglove's clock follows the run. Viewer clients only receive: the server
offers no client-publish capability, and whatever a client sends or however it disconnects is
the SDK's concern, never the run's (best-effort subscriptions: the run does not wait on us).
"""

from __future__ import annotations

import ipaddress
import sys

import foxglove
from foxglove.channels import (FrameTransformsChannel, PoseInFrameChannel, PosesInFrameChannel,
                               SceneUpdateChannel)
from foxglove.websocket import Capability
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from quad_msgs.msg import ControlInput, MpcStatus, QuadState

from quad_mpc import frames
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.ros.qos import LATCHED, VIEW
from quad_mpc.topics import NAMES as TOPICS   # relative: resolved in the node's namespace
from quad_mpc.topics import namespace
from quad_mpc.viewer import messages as fm
from quad_mpc.viewer.scene import Trail, body_frame, body_geometry, channels, decimate
from quad_sim.errors import ConfigError

BODY_ENTITY = "body"

#: A fleet's simulated time going back this far [ns] is a new run.
NEW_RUN_NS = 1_000_000_000


class VehicleView:
    """One vehicle's part of the live view: its subscriptions, channels, flown path and
    reference (names in ``ns``; ``""``: the node's own namespace, relative names)."""

    def __init__(self, node: "ViewerNode", ns: str, frame: str, topics_ns: str) -> None:
        self.node, self.ns, self.frame = node, ns, frame
        self.trail = Trail(node.spacing, node.trail_points)
        self.last_state_ns: int | None = None
        self.next_pose_ns = 0
        self.reference: tuple[int, object] | None = None   # (stamp, PosesInFrame)
        ch, ctx = channels(topics_ns), node.ctx
        self.ch_pose = PoseInFrameChannel(ch["pose"], context=ctx)
        self.ch_body = SceneUpdateChannel(ch["body"], context=ctx)
        self.ch_trail = PosesInFrameChannel(ch["flown_path"], context=ctx)
        self.ch_ref = PosesInFrameChannel(ch["reference_path"], context=ctx)
        self.ch_pred = PosesInFrameChannel(ch["predicted_path"], context=ctx)
        self.ch_setpoint = PoseInFrameChannel(ch["setpoint"], context=ctx)
        self.ch_control = foxglove.Channel(ch["control"], schema=fm.CONTROL_SCHEMA, context=ctx)
        self.ch_status = foxglove.Channel(ch["status"], schema=fm.STATUS_SCHEMA, context=ctx)
        name = (lambda role: TOPICS[role]) if not ns else (lambda role: f"{ns}/{TOPICS[role]}")
        sub = node.create_subscription
        sub(QuadState, name("state"), self._on_state, VIEW)
        sub(Path, name("reference_path"), self._on_reference, LATCHED)
        sub(Path, name("predicted_path"), self._on_predicted, VIEW)
        sub(PoseStamped, name("setpoint"), self._on_setpoint, VIEW)
        sub(ControlInput, name("control"), self._on_control, VIEW)
        sub(MpcStatus, name("status"), self._on_status, VIEW)

    # ------------------------------------------------------------------ ROS -> Foxglove
    def _on_state(self, msg: QuadState) -> None:
        try:
            x = cv.msg_to_state(msg)
        except ConfigError as exc:
            return self.node.bad("state", exc)
        t_ns = cv.time_to_ns(msg.header.stamp)
        if self.last_state_ns is not None and t_ns < self.last_state_ns:
            self.node.get_logger().info(f"{self.ns or 'vehicle'}: simulated time went back: a "
                                        "new run, flown path cleared")
            self.trail.clear()
            self.next_pose_ns = 0
        self.last_state_ns = t_ns
        enu = frames.state_to_enu(x)
        self.trail.append(enu["position"])
        if t_ns < self.next_pose_ns:
            return
        self.next_pose_ns = t_ns + self.node.pose_period_ns
        p, q = enu["position"], enu["orientation"]
        self.node.ch_tf.log(fm.frame_transform(t_ns, cv.WORLD_ENU, self.frame, p, q),
                            log_time=t_ns)
        self.ch_pose.log(fm.pose_in_frame(t_ns, cv.WORLD_ENU, p, q), log_time=t_ns)
        self.node.broadcast_time(t_ns)

    def _on_reference(self, msg: Path) -> None:
        try:
            pos, quat = cv.path_to_arrays(msg)
        except ConfigError as exc:
            return self.node.bad("reference path", exc)
        keep = decimate(pos, self.node.path_points)
        t_ns = cv.time_to_ns(msg.header.stamp)
        self.reference = (t_ns, fm.poses_in_frame(t_ns, cv.WORLD_ENU, pos[keep], quat[keep]))
        self.ch_ref.log(self.reference[1], log_time=t_ns)

    def _forward(self, what: str, msg, convert, channel, build) -> None:
        """``channel.log(build(t_ns, convert(msg)))`` at the message's stamp; a message that
        ``convert`` refuses is logged (throttled) and skipped."""
        try:
            values = convert(msg)
        except ConfigError as exc:
            return self.node.bad(what, exc)
        t_ns = cv.time_to_ns(msg.header.stamp)
        channel.log(build(t_ns, values), log_time=t_ns)

    def _on_predicted(self, msg: Path) -> None:
        self._forward("predicted path", msg, cv.path_to_arrays, self.ch_pred,
                      lambda t_ns, v: fm.poses_in_frame(t_ns, cv.WORLD_ENU, *v))

    def _on_setpoint(self, msg: PoseStamped) -> None:
        self._forward("setpoint", msg, cv.pose_to_arrays, self.ch_setpoint,
                      lambda t_ns, v: fm.pose_in_frame(t_ns, cv.WORLD_ENU, *v))

    def _on_control(self, msg: ControlInput) -> None:
        self._forward("control", msg, cv.msg_to_control, self.ch_control,
                      lambda t_ns, u: {"t": t_ns * 1e-9,
                                       **{f"u{i + 1}": float(v) for i, v in enumerate(u)}})

    def _on_status(self, msg: MpcStatus) -> None:
        self._forward("status", msg, cv.status_to_dict, self.ch_status, lambda t_ns, d: d)

    def refresh(self) -> None:
        """Re-send what changes slowly or never: a client that joins mid-run gets it too."""
        t_ns = self.last_state_ns or 0
        self.ch_body.log(fm.body_scene(self.node.geometry, self.frame, t_ns, BODY_ENTITY),
                         log_time=t_ns)
        trail = self.trail.points()
        if len(trail):
            self.ch_trail.log(fm.poses_in_frame(t_ns, cv.WORLD_ENU, trail), log_time=t_ns)
        if self.reference is not None:
            self.ch_ref.log(self.reference[1], log_time=max(t_ns, self.reference[0]))


class ViewerNode(QuadNode):
    """Foxglove WebSocket server fed from the ROS graph."""

    def __init__(self) -> None:
        super().__init__("viewer_node")
        cfg = self.declare_schema()
        host, port, arm = cfg.host, cfg.port, cfg.vehicle.arm_length
        self.pose_period_ns = cv.seconds_to_ns(cfg.pose_period)
        self.spacing, self.trail_points = cfg.trail_spacing, cfg.trail_max_points
        self.path_points, refresh = cfg.path_max_points, cfg.refresh_period

        self.geometry = body_geometry(arm)
        self.time_ns = -1            # latest simulated time broadcast
        self.ctx = foxglove.Context()
        self.ch_tf = FrameTransformsChannel(channels()["tf"], context=self.ctx)
        if cfg.vehicles:
            self.views = [VehicleView(self, namespace(v), body_frame(namespace(v)),
                                      namespace(v)) for v in cfg.vehicles]
        else:   # this node's own vehicle, under today's names
            self.views = [VehicleView(self, "", cv.BODY_FLU, self.get_namespace())]
        self.server = self._serve(host, port)
        self.create_timer(refresh, self._refresh)

    def _serve(self, host: str, port: int):
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = host == "localhost"
        try:
            server = foxglove.start_server(name="quad_mpc", host=host, port=port,
                                           capabilities=[Capability.Time], context=self.ctx)
        except Exception as exc:   # the SDK raises its own RuntimeError subclasses
            raise ConfigError(f"cannot serve the live view on {host}:{port}: {exc} (host must "
                              "be an address of this machine, default 127.0.0.1; if the port "
                              "is taken, choose another with -p port:=<n>, 0 = any free "
                              "port)") from None
        if not loopback:
            self.get_logger().warning(f"the live view is served on {host}, not only on this "
                                      "machine: anyone who can reach it can watch the run")
        self.get_logger().info(f"live view on ws://{host}:{server.port} (Foxglove: Open "
                               "connection -> Foxglove WebSocket)")
        return server

    # ------------------------------------------------------------------ shared
    def bad(self, what: str, exc: Exception) -> None:
        self.get_logger().warning(f"ignored a bad {what} message: {exc}",
                                  throttle_duration_sec=2.0)

    def broadcast_time(self, t_ns: int) -> None:
        """The simulated time of a state: of the one vehicle, or the latest of a fleet's (the
        vehicles' states interleave), unless it went back by a second (a new run)."""
        if len(self.views) == 1 or t_ns > self.time_ns or t_ns < self.time_ns - NEW_RUN_NS:
            self.time_ns = t_ns
            self.server.broadcast_time(t_ns)

    def _refresh(self) -> None:
        for view in self.views:
            view.refresh()

    def on_stop(self) -> None:
        self.server.stop()


def main(args=None) -> int:
    return main_for(ViewerNode, args)


if __name__ == "__main__":
    sys.exit(main())
