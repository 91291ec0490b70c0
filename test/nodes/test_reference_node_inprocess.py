"""reference_node without DDS traffic: its ROS-free helpers (spec from parameters, path
decimation) and the node's parameter handling in-process. The splice maths it calls is tested
in test/core/trajectories/test_splice.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter

from quad_mpc.ros.nodes import reference_node as rn
from quad_mpc.trajectories import make_trajectory, splice
from quad_sim.errors import ConfigError
from quad_mpc.testing import ros_context

pytestmark = pytest.mark.ros

WAYPOINTS = Path(__file__).resolve().parents[2] / "config" / "waypoints_example.yaml"


# ------------------------------------------------------------------------ ROS-free helpers
@pytest.mark.parametrize("text,expected", [("", {}), ("  ", {}), ("null", {}),
                                           ("{radius: 2.0, omega: 0.2}",
                                            {"radius": 2.0, "omega": 0.2}),
                                           ('{"radius": 2, "center": [1, 2]}',
                                            {"radius": 2, "center": [1, 2]})])
def test_parse_params_yaml_accepts_yaml_and_json(text, expected):
    assert rn.parse_params_yaml(text) == expected


@pytest.mark.parametrize("text,reason", [("[1, 2]", "mapping"), ("3.0", "mapping"),
                                         ("{type: helix}", "trajectory.type"),
                                         ("a: [1, 2", "not valid YAML")])
def test_parse_params_yaml_refuses(text, reason):
    with pytest.raises(ConfigError, match=reason):
        rn.parse_params_yaml(text)


def test_build_spec_uses_the_file_for_waypoints_only():
    assert rn.build_spec("waypoints", "", "a.yaml") == {"type": "waypoints", "file": "a.yaml"}
    assert rn.build_spec("circle", "{radius: 3}", "a.yaml") == {"type": "circle", "radius": 3}
    with pytest.raises(ConfigError, match="not both"):
        rn.build_spec("waypoints", "{file: b.yaml}", "a.yaml")
    with pytest.raises(ConfigError, match="empty"):
        rn.build_spec("", "", "")


@pytest.mark.parametrize("n", [1, 2, 1999, 2000, 2001, 2002, 4001, 12001, 1_000_000])
def test_decimation_indices(n):
    idx = rn.decimation_indices(n)
    assert len(idx) <= rn.MAX_PATH_POSES
    assert idx[0] == 0 and idx[-1] == n - 1
    assert np.all(np.diff(idx) > 0)
    if n <= rn.MAX_PATH_POSES:
        assert len(idx) == n
    else:
        assert len(idx) > rn.MAX_PATH_POSES // 2       # not decimated more than needed


# ------------------------------------------------------------------------ node in-process
def _node(ctx, **params):
    overrides = [Parameter(k.replace("__", "."), value=v) for k, v in params.items()]
    return rn.ReferenceNode(context=ctx, parameter_overrides=overrides)


def test_node_defaults_publish_the_paper_circle_for_default_duration():
    with ros_context() as ctx:
        node = _node(ctx, use_sim_time=True)
        try:
            assert node.start_ns == 0 and node.revision == 0
            expected = make_trajectory({"type": "circle"}).discretize(0.01, 120.0)
            np.testing.assert_array_equal(node.sampled.positions, expected.positions)
        finally:
            node.destroy_node()


def test_node_waypoint_file_uses_its_own_duration_and_start_time():
    with ros_context() as ctx:
        node = _node(ctx, trajectory__type="waypoints", trajectory__file=str(WAYPOINTS),
                     sample_dt=0.02, start_time=5.0)
        try:
            expected = make_trajectory({"type": "waypoints", "file": str(WAYPOINTS)})
            assert math.isfinite(expected.duration)
            assert node.start_ns == 5_000_000_000
            ref = expected.discretize(0.02)
            np.testing.assert_array_equal(node.sampled.positions, ref.positions)
        finally:
            node.destroy_node()


@pytest.mark.parametrize("params,reason", [
    ({"trajectory__type": "nope"}, "unknown trajectory type"),
    ({"trajectory__params_yaml": "{radius: -2.0}"}, "radius"),
    ({"switch_time": -0.5}, "switch_time"),
    ({"trajectory__type": "waypoints", "trajectory__file": "/nonexistent/wp.yaml"},
     "cannot read"),
])
def test_node_refuses_to_start_with_a_bad_configuration(params, reason):
    with ros_context() as ctx:
        with pytest.raises(ConfigError, match=reason):
            _node(ctx, **params)


def test_node_parameter_changes():
    with ros_context() as ctx:
        node = _node(ctx, use_sim_time=True, duration=10.0, trajectory__params_yaml="{}")
        try:
            first = node.sampled
            # a refused change keeps the trajectory, the revision and the parameter value
            res = node.set_parameters([Parameter("trajectory.params_yaml",
                                                 value="{radius: 1.0, climb_rate: 0.3}")])[0]
            assert not res.successful and "climb_rate" in res.reason
            assert node.revision == 0 and node.sampled is first
            assert node.get_parameter("trajectory.params_yaml").value == "{}"
            # switch_time alone: stored, no revision
            assert node.set_parameters([Parameter("switch_time", value=4.0)])[0].successful
            assert node.revision == 0 and node.switch_time == 4.0
            # atomic type + params: one revision, at switch_time
            res = node.set_parameters_atomically([
                Parameter("trajectory.type", value="helix"),
                Parameter("trajectory.params_yaml", value="{radius: 1.0, climb_rate: 0.3}")])
            assert res.successful, res.reason
            assert node.revision == 1 and node.active_traj.name == "helix"
            expected = splice(first, make_trajectory(
                {"type": "helix", "radius": 1.0, "climb_rate": 0.3}), 4.0, 10.0)
            np.testing.assert_array_equal(node.sampled.positions, expected.positions)
            # immediate switch at the node clock (sim time, no /clock yet: t = 0)
            assert node.set_parameters([Parameter("switch_time", value=-1.0)])[0].successful
            # plain set_parameters applies one at a time: each must be valid on its own
            # (circle would refuse helix's climb_rate, so params first) and each publishes
            results = node.set_parameters([Parameter("trajectory.params_yaml", value=""),
                                           Parameter("trajectory.type", value="circle")])
            assert all(r.successful for r in results), results
            assert node.revision == 3
            np.testing.assert_array_equal(
                node.sampled.positions,
                make_trajectory({"type": "circle"}).discretize(0.01, 10.0).positions)
        finally:
            node.destroy_node()
