"""The Foxglove layouts shipped in ``config/foxglove/``: one for the live view (``viewer_node``),
one for a recorded bag, and one for the live view of the example fleet
(``config/scenarios/fleet_circles.yaml``, ``viewer_node -p vehicles:='[uav1, uav2, uav3]'``),
built with the SDK's layout types (``foxglove.layouts``) so that their JSON follows the app's
format; the shipped files are checked against this module.

Both show a 3D view (the body drawing, the flown, reference and predicted paths; from a bag the
body is placed by the recorded ``/tf`` and drawn from the ``markers`` topic), position against
reference per ENU axis, the controls and the solver time. They
differ in topic names and time axis: live messages are logged at simulated time (plots use the
receive time), a bag's ROS messages carry it in ``header.stamp``.

Write the files with ``python -m quad_mpc.viewer.layouts config/foxglove``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from quad_mpc.frames import BODY_FLU as BODY_FRAME
from quad_mpc.frames import WORLD_ENU as WORLD_FRAME
from quad_mpc.frames import vehicle_frames
from quad_mpc.topics import NAMESPACE, TOPICS
from quad_mpc.viewer.scene import CHANNELS, channels

LAYOUT_FILES = {"live": "live.json", "bag": "bag.json", "fleet": "fleet.json"}
"""Layout name -> file name in ``config/foxglove/``."""

ACTUAL, REFERENCE, PREDICTED = "#2ca02c", "#1f77b4", "#ff7f0e"
#: One colour per vehicle of a fleet (matplotlib's tab10 after the three above).
FLEET_COLORS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")

#: The example fleet the fleet layout shows.
FLEET_SCENARIO = "fleet_circles"


def fleet_namespaces() -> list[str]:
    """The vehicle namespaces of the example fleet (``config/scenarios/fleet_circles.yaml``)."""
    from quad_mpc.fleet import Fleet

    return Fleet.load(FLEET_SCENARIO).namespaces


def _sources(kind: str) -> dict[str, str]:
    """Message paths of the plotted values for ``kind`` ("live" or "bag")."""
    if kind == "live":
        return {"position": f"{CHANNELS['pose']}.pose.position",
                "setpoint": f"{CHANNELS['setpoint']}.pose.position",
                "control": CHANNELS["control"], "status": CHANNELS["status"],
                "time": "receiveTime"}
    return {"position": f"{TOPICS['odom']}.pose.pose.position",
            "setpoint": f"{TOPICS['setpoint']}.pose.position",
            "control": TOPICS["control"], "status": TOPICS["status"], "time": "headerStamp"}


def _plot(title: str, series: list[tuple[str, str, str]], time: str, y_label: str,
          **config) -> fl.PlotPanel:
    paths = [fl.PlotSeries(value=value, label=label, color=color, timestamp_method=time)
             for value, label, color in series]
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=paths, show_legend=True, legend_display="top", y_axis_label=y_label, **config))


def _three_d(kind: str) -> fl.ThreeDeePanel:
    line = lambda color, width: fl.BaseRendererPosesTopicSettings(  # noqa: E731
        visible=True, type="line", line_width=width, gradient=(color, color))
    topics = {CHANNELS["reference_path"]: line(REFERENCE, 0.03),
              CHANNELS["predicted_path"]: line(PREDICTED, 0.04)}
    if kind == "live":
        topics[CHANNELS["body"]] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        topics[CHANNELS["flown_path"]] = line(ACTUAL, 0.03)
        follow = BODY_FRAME
    else:
        # The bag's TF tree places the body markers (quad/base_link) and the view follows it;
        # the markers draw the flown path too.
        topics[TOPICS["markers"]] = fl.BaseRendererRosMarkerTopicSettings(visible=True)
        follow = vehicle_frames(NAMESPACE)[1]
        return fl.ThreeDeePanel(title="vehicle (ENU)", config=fl.ThreeDeeConfig(
            fixed_frame=WORLD_FRAME, follow_tf=follow, follow_mode="follow-position",
            topics=topics, scene=fl.BaseRendererSceneSettings(
                transforms=fl.BaseRendererTransforms(visible=True, show_label=False))))
    return fl.ThreeDeePanel(title="vehicle (ENU)", config=fl.ThreeDeeConfig(
        fixed_frame=WORLD_FRAME, follow_tf=follow, follow_mode="follow-position",
        topics=topics))


def _fleet(namespaces: list[str]) -> fl.Layout:
    """Every vehicle in one 3D view (one colour each: flown path, reference thin, predicted
    thick), their top view, and their solve times (live; simulated receive time)."""
    line = lambda color, width: fl.BaseRendererPosesTopicSettings(  # noqa: E731
        visible=True, type="line", line_width=width, gradient=(color, color))
    topics: dict = {}
    top, solve = [], []
    for i, ns in enumerate(namespaces):
        ch, color, name = channels(ns), FLEET_COLORS[i % len(FLEET_COLORS)], ns.strip("/")
        topics[ch["body"]] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        topics[ch["flown_path"]] = line(color, 0.03)
        topics[ch["reference_path"]] = line(color, 0.01)
        topics[ch["predicted_path"]] = line(color, 0.05)
        top.append(fl.PlotSeries(value=f"{ch['pose']}.pose.position.y", label=name,
                                 color=color, timestamp_method="receiveTime"))
        solve.append(fl.PlotSeries(value=f"{ch['status']}.solve_time", label=name, color=color,
                                   timestamp_method="receiveTime"))
    three_d = fl.ThreeDeePanel(title="fleet (ENU)", config=fl.ThreeDeeConfig(
        fixed_frame=WORLD_FRAME, follow_tf=WORLD_FRAME, follow_mode="follow-position",
        topics=topics))
    top_view = fl.PlotPanel(title="top view: north vs east [m]", config=fl.PlotConfig(
        paths=top, show_legend=True, legend_display="top", y_axis_label="north [m]",
        x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(
            value=f"{channels(namespaces[0])['pose']}.pose.position.x")))
    solver = fl.PlotPanel(title="solver time [s]", config=fl.PlotConfig(
        paths=solve, show_legend=True, legend_display="top", y_axis_label="s"))
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=top_view), fl.SplitItem(content=solver)]))]))


def layout(kind: str) -> fl.Layout:
    """The layout for ``kind``: "live" (viewer_node), "bag" (a recorded MCAP bag) or "fleet"
    (viewer_node showing the example fleet)."""
    if kind not in LAYOUT_FILES:
        raise ValueError(f"unknown layout {kind!r}: choose one of {sorted(LAYOUT_FILES)}")
    if kind == "fleet":
        return _fleet(fleet_namespaces())
    src = _sources(kind)
    t = src["time"]
    tracking = [
        fl.SplitItem(content=_plot(
            f"{axis} (ENU {name}) [m]",
            [(f"{src['position']}.{axis}", "vehicle", ACTUAL),
             (f"{src['setpoint']}.{axis}", "reference", REFERENCE)], t, "m"))
        for axis, name in (("x", "east"), ("y", "north"), ("z", "up"))]
    if kind == "bag":
        # The top view of the flown path, from every odometry message.
        tracking.append(fl.SplitItem(content=_plot(
            "top view: north vs east [m]",
            [(f"{src['position']}.y", "vehicle", ACTUAL),
             (f"{src['setpoint']}.y", "reference", REFERENCE)], t, "north [m]",
            x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=f"{src['position']}.x"))))
    bottom = [
        fl.SplitItem(content=_plot("thrust u1 [N]", [(f"{src['control']}.u1", "u1", ACTUAL)],
                                   t, "N")),
        fl.SplitItem(content=_plot(
            "u2, u3 [N], u4 [N m]", [(f"{src['control']}.u2", "u2", ACTUAL),
                                     (f"{src['control']}.u3", "u3", REFERENCE),
                                     (f"{src['control']}.u4", "u4", PREDICTED)], t, "")),
        fl.SplitItem(content=_plot(
            "solver time [s]", [(f"{src['status']}.solve_time", "solve", ACTUAL),
                                (f"{src['status']}.step_time", "step", PREDICTED)], t, "s")),
    ]
    top = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=_three_d(kind)),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column",
                                                             items=tracking))])
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=top),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=bottom))]))


def layout_json(kind: str) -> str:
    """The layout file's text: the SDK's JSON, indented for review, newline-terminated."""
    return json.dumps(json.loads(layout(kind).to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m quad_mpc.viewer.layouts",
        description="Write the Foxglove layouts (live view, recorded bag, fleet) into a "
        "directory.")
    parser.add_argument("directory", type=Path, help="output directory (config/foxglove)")
    args = parser.parse_args(argv)
    args.directory.mkdir(parents=True, exist_ok=True)
    for kind, name in LAYOUT_FILES.items():
        (args.directory / name).write_text(layout_json(kind), encoding="utf-8")
        print(args.directory / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
