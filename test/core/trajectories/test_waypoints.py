"""Tests of quad_mpc.trajectories.waypoints."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from quad_mpc.trajectories import check_limits, make_trajectory

from .cases import EXAMPLE, WPS


@pytest.mark.parametrize("interp", ["quintic", "cubic"])
def test_waypoints_pass_through_and_are_c2(interp):
    tr = make_trajectory({"type": "waypoints", "waypoints": WPS, "interpolation": interp})
    times = np.array([w["t"] for w in WPS])
    s = tr.sample_many(times)
    np.testing.assert_array_equal(s.position, np.array([w["position"] for w in WPS]))
    np.testing.assert_allclose(np.mod(s.yaw - [w["yaw"] for w in WPS] + np.pi, 2 * np.pi),
                               np.pi, atol=1e-12)
    # Interior joins: left and right limits of velocity and acceleration agree.
    eps = 1e-7
    left, right = tr.sample_many(times[1:-1] - eps), tr.sample_many(times[1:-1] + eps)
    np.testing.assert_allclose(left.velocity, right.velocity, atol=1e-5)
    np.testing.assert_allclose(left.acceleration, right.acceleration, atol=1e-5)
    np.testing.assert_allclose(left.yaw_rate, right.yaw_rate, atol=1e-5)
    # Yaw is continuous through the -pi/pi wrap between waypoints 2 and 3.
    yaw = tr.sample_many(np.linspace(7.0, 8.5, 301)).yaw
    assert np.max(np.abs(np.diff(yaw))) < 0.01
    # Zero end velocity for both; zero end acceleration too for the quintic.
    ends = tr.sample_many(times[[0, -1]])
    np.testing.assert_allclose(ends.velocity, 0.0, atol=1e-12)
    if interp == "quintic":
        np.testing.assert_allclose(ends.acceleration, 0.0, atol=1e-12)


def test_waypoint_file_and_base_dir(tmp_path):
    from_file = make_trajectory({"type": "waypoints", "file": str(EXAMPLE)})
    rel = make_trajectory({"type": "waypoints", "file": EXAMPLE.name}, base_dir=EXAMPLE.parent)
    assert from_file == rel
    assert from_file.duration == 24.0
    assert check_limits(from_file, v_max=1.0, a_max=1.0, dt=0.05) == []
    # A bare list is accepted too; spec keys override the file's.
    f = tmp_path / "list.yaml"
    f.write_text(yaml.safe_dump(WPS))
    tr = make_trajectory({"type": "waypoints", "file": str(f), "interpolation": "cubic"})
    assert tr.interpolation == "cubic" and len(tr.times) == len(WPS)
