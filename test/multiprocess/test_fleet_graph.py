"""A fleet in one graph (fleet_node + per-vehicle mpc_node and reference_node + one recorder):
two vehicles side by side on different trajectories each fly exactly their solo run, no topic of
one reaches the other's nodes, the one bag holds both; bad fleets are one clear error."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from quad_mpc import closed_loop
from quad_mpc.analysis import bag_vehicles, evaluate, extract
from quad_mpc.fleet import Fleet
from quad_mpc.ros import launch
from quad_mpc.topics import role_of

pytestmark = pytest.mark.multiprocess

TWO = {
    "name": "side_by_side", "duration": 2.0, "controller": {"preset": "fast"},
    "trajectory": {"type": "circle", "radius": 2.0, "omega": 0.3},
    "fleet": {
        "uav1": {"plant": {"initial_state": [0, 2, -4, 0, 0, 0, 0, 0, 0, 0, 0, 0]}},
        "uav2": {"seed": 7, "trajectory": {"type": "setpoint", "position": [5.0, 2.0, -5.0]},
                 "plant": {"initial_state": [4, 2, -4, 0, 0, 0, 0, 0, 0, 0, 0, 0],
                           "input_disturbances": [{"kind": "constant", "value": 0.1}]}},
    },
}


def _endpoints(node) -> dict[str, set[str]]:
    """Vehicle topic -> fully qualified names of the nodes publishing or subscribing to it."""
    out: dict[str, set[str]] = {}
    for name, _types in node.get_topic_names_and_types():
        role = role_of(name)
        if role is None or role[0] in ("", "/"):
            continue
        infos = node.get_publishers_info_by_topic(name) + node.get_subscriptions_info_by_topic(
            name)
        # An endpoint seen before its node's name is discovered is named later on.
        out.setdefault(name, set()).update(
            f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos
            if i.node_name != "_NODE_NAME_UNKNOWN_")
    return out


def test_two_vehicles_fly_their_solo_runs_and_never_hear_each_other(tmp_path, ros_graph):
    fleet = Fleet.from_mapping(TWO)
    result: dict = {}
    flight = threading.Thread(target=lambda: result.update(
        run=launch.run_ros(fleet, tmp_path / "bag", timeout=400)), daemon=True)
    seen: dict[str, set[str]] = {}
    probe = ros_graph.node              # on the test's domain, which the flight inherits
    flight.start()
    while flight.is_alive():
        for topic, nodes in _endpoints(probe).items():
            seen.setdefault(topic, set()).update(nodes)
        time.sleep(0.2)
    flight.join()
    run = result["run"]
    assert run.ok, run.exit_codes

    # Each vehicle's numbers are its solo run's.
    assert bag_vehicles(run.bag_dir) == ["/uav1", "/uav2"]
    for ns, scenario in fleet:
        ros = evaluate(extract(run.bag_dir, ns)).to_json()["tracking"]
        alone = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
        for ax in "xyz":
            assert abs(ros[ax]["rmse"] - alone[ax]["rmse"]) <= 1e-9, (ns, ax, ros[ax], alone[ax])
    a, b = (evaluate(extract(run.bag_dir, ns)).to_json()["tracking"]["x"]["rmse"]
            for ns in ("uav1", "uav2"))
    assert a != b   # two different flights, not one recorded twice

    # One TF tree per vehicle under its own frame prefix, below the common map (REP 105).
    from quad_mpc.bag import BagReader

    edges = {(t.header.frame_id, t.child_frame_id)
             for m in BagReader(run.bag_dir).messages(["/tf", "/tf_static"])
             for t in m.decoded.transforms}
    assert edges == {("map", "uav1/odom"), ("uav1/odom", "uav1/base_link"),
                     ("map", "uav2/odom"), ("uav2/odom", "uav2/base_link")}, edges

    # No topic of one vehicle has an endpoint of the other's nodes (the recorder records all).
    for ns in ("/uav1", "/uav2"):
        mine = {t for t in seen if t.startswith(ns + "/")}
        assert {f"{ns}/control", f"{ns}/measurement", f"{ns}/reference"} <= mine, seen
        for topic in mine:
            strangers = {n for n in seen[topic]
                         if not n.startswith(ns + "/") and n != "/quad/recorder_node"}
            assert not strangers, (topic, strangers)
        assert {f"{ns}/mpc_node", f"{ns}/sim_node"} <= seen[f"{ns}/control"]

    # replay knows the vehicles too: a fresh controller answers uav2's measurements as the
    # recorded one did.
    proc = ros_graph.start("replay", args=[str(run.bag_dir), "--regression", "--namespace",
                                           "uav2"], ready=False)
    code = proc.wait(240)
    out, err = proc.output()
    assert code == 0 and "recorded /uav2/control" in out and "bit-identical" in out, out + err


def test_a_repeated_vehicle_name_is_one_error_before_anything_starts(ros_graph):
    proc = ros_graph.start("fleet_node", args=["--ros-args", "-p",
                                               "vehicles:=[uav1, uav2, /uav1]"], ready=False)
    code = ros_graph.wait_for_exit(proc, 60)
    out, err = proc.output()
    assert code == 2, out + err
    assert "vehicles 'uav1' and '/uav1' have the same namespace /uav1" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in out + err


def test_two_controllers_in_one_namespace_stop_the_simulator_before_the_start(ros_graph,
                                                                             monkeypatch):
    common = ["--ros-args", "-r", "__ns:=/twin", "--params-file", "config/ros/paper.yaml"]
    monkeypatch.chdir(Path(__file__).resolve().parents[2])        # config/ros/ paths
    ros_graph.start("reference_node", args=["--ros-args", "-r", "__ns:=/twin", "-p",
                                            "trajectory.type:=circle"])
    ros_graph.start("mpc_node", args=common)                  # on the graph, in /twin
    ros_graph.start("mpc_node", args=common, ready=False)     # its twin, same name
    sim = ros_graph.start("sim_node", args=common + [
        "-p", "duration:=1.0",
        # the twin must be discovered before the start check, also when the first is fast
        # to confirm
        "-p", "start_delay:=3.0"], ready=False)
    code = ros_graph.wait_for_exit(sim, 120)
    out, err = sim.output()
    assert code == 2, out + err
    assert "more than one node named /twin/mpc_node in the graph" in out + err
    assert "starting the run" not in out + err
