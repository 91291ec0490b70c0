"""quad_mpc.markers: the body in its base_link (FLU), the paths as ENU line strips in map."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from quad_mpc import markers
from quad_sim.errors import ConfigError


def test_body_is_drawn_in_the_vehicle_body_frame_and_follows_it():
    arms, rotors = markers.body_markers("uav2/base_link", arm_length=0.23)
    assert {arms.frame_id, rotors.frame_id} == {"uav2/base_link"}
    assert arms.frame_locked and rotors.frame_locked
    assert arms.kind == "line_list" and len(arms.points) == 4     # two arms, two ends each
    np.testing.assert_allclose(np.linalg.norm(rotors.points, axis=1), 0.23)
    np.testing.assert_allclose(rotors.points[0], [0.23, 0.0, 0.0])   # rotor 1 in front (+x FLU)
    with pytest.raises(ConfigError, match="arm_length"):
        markers.body_markers("base_link", arm_length=0.0)


def test_paths_are_enu_line_strips_in_map():
    ned = np.array([[1.0, 2.0, -3.0], [4.0, 5.0, -6.0]])
    m = markers.path_marker_ned(markers.NS_REFERENCE, ned)
    assert (m.ns, m.kind, m.frame_id) == ("reference_path", "line_strip", "map")
    np.testing.assert_array_equal(m.points, [[2.0, 1.0, 3.0], [5.0, 4.0, 6.0]])
    assert len({markers.COLORS[ns] for ns in (markers.NS_FLOWN, markers.NS_REFERENCE,
                                              markers.NS_PREDICTED)}) == 3


def test_the_module_examples_run():
    assert doctest.testmod(markers).failed == 0
