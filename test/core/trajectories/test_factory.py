"""Tests of quad_mpc.trajectories.factory: specs to trajectories and back."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from quad_mpc.trajectories import TRAJECTORY_TYPES, Hover, Setpoint, make_trajectory
from quad_sim.errors import ConfigError

from .cases import active_times, analytic_cases


@pytest.mark.parametrize("tr", analytic_cases() + [Setpoint(position=(1, 2, -3), yaw=0.3),
                                                    Hover(position=(0, 0, -2), t0=1.0)],
                         ids=lambda tr: tr.name)
def test_spec_round_trip_through_yaml(tr):
    spec = tr.to_spec()
    assert spec["type"] in TRAJECTORY_TYPES
    back = make_trajectory(yaml.safe_load(yaml.safe_dump(spec)))
    assert type(back) is type(tr) and back == tr
    t = active_times(tr, 10)
    assert np.array_equal(back.sample_many(t).position, tr.sample_many(t).position)


def test_spec_examples():
    c = make_trajectory({"type": "circle", "radius": 2.0, "omega": 0.2, "altitude": 3.0,
                         "center": [1, 1], "duration": None})
    assert c.radius == 2.0 and c.center == (1.0, 1.0) and math.isinf(c.duration)
    assert make_trajectory(c) is c


@pytest.mark.parametrize("spec, match", [
    ({"type": "spiral"}, r"unknown trajectory type 'spiral'; known types: \['circle'"),
    ({"radius": 1.0}, "lacks 'type'"),
    ({"type": "circle", "radius": 1.0, "raduis": 2.0}, r"unknown key\(s\) \['raduis'\]"),
    ({"type": "circle", "radius": float("nan")}, "radius must be finite"),
    ({"type": "circle", "radius": -1.0}, "radius must be >= 0"),
    ({"type": "circle", "center": [0, 0, 0]}, "center must have 2 elements"),
    ({"type": "helix", "omega": "fast"}, "omega must be a number"),
    ({"type": "setpoint", "position": [1, 2]}, "position must have 3 elements"),
    ({"type": "circle", "duration": 0.0}, "duration must be > 0"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]},
                                         {"t": 0, "position": [1, 0, 0]}]},
     "strictly increasing"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]}]}, "at least 2"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0], "yaw": 0},
                                         {"t": 1, "position": [1, 0, 0]}]}, "every entry"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "pos": [0, 0, 0]}]}, "unknown key"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, np.inf]},
                                         {"t": 1, "position": [1, 0, 0]}]}, "finite"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]},
                                         {"t": 1, "position": [1, 0, 0]}],
      "interpolation": "linear"}, "interpolation must be one of"),
    ({"type": "waypoints"}, "exactly one of 'file'"),
    ({"type": "waypoints", "file": "/nonexistent/wp.yaml"}, "cannot read waypoint file"),
    ({"type": "setpoints", "transition": 5.0, "setpoints": [
        {"t": 0, "position": [0, 0, 0]}, {"t": 1, "position": [1, 0, 0]},
        {"t": 3, "position": [1, 1, 0]}]}, "transition 5.0 s is longer"),
    ({"type": "lissajous", "omega": [0.1, 0.2]}, "omega must have 3 elements"),
])
def test_config_errors(spec, match):
    with pytest.raises(ConfigError, match=match):
        make_trajectory(spec)
