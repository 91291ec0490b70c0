"""NED/FRD <-> ENU/FLU conversion (quad_mpc.frames): the one place frames meet."""

import math

import numpy as np
import pytest

from quad_mpc import frames
from quad_sim.dynamics import rotation_matrix


def test_position_axes():
    # 1 m north, 2 m east, 3 m up (z = -3 NED) -> ENU (east, north, up) = (2, 1, 3)
    np.testing.assert_array_equal(frames.ned_to_enu([1.0, 2.0, -3.0]), [2.0, 1.0, 3.0])
    np.testing.assert_array_equal(frames.enu_to_ned([2.0, 1.0, 3.0]), [1.0, 2.0, -3.0])
    pts = np.random.default_rng(0).normal(size=(10, 3))
    np.testing.assert_array_equal(frames.enu_to_ned(frames.ned_to_enu(pts)), pts)


def test_yaw_north_is_enu_plus_90_deg():
    q = frames.attitude_ned_to_enu(0.0, 0.0, 0.0)
    np.testing.assert_allclose(q, [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    # Facing east in NED (psi = +90 deg) is yaw 0 in ENU: identity quaternion.
    np.testing.assert_allclose(frames.attitude_ned_to_enu(0, 0, math.pi / 2), [0, 0, 0, 1],
                               atol=1e-15)


@pytest.mark.parametrize("seed", range(20))
def test_attitude_roundtrip_and_consistency(seed):
    rng = np.random.default_rng(seed)
    phi, psi = rng.uniform(-3.0, 3.0, 2)
    theta = rng.uniform(-1.5, 1.5)
    q = frames.attitude_ned_to_enu(phi, theta, psi)
    assert abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(frames.euler_from_enu_quaternion(q), [phi, theta, psi], atol=1e-9)
    # A body-forward vector must point the same physical way in both frame conventions.
    fwd_ned = rotation_matrix(phi, theta, psi) @ [1.0, 0.0, 0.0]
    fwd_enu = frames.matrix_from_quaternion(q) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(frames.ned_to_enu(fwd_ned), fwd_enu, atol=1e-12)
    # Body down (FRD z) is body -z in FLU.
    down_ned = rotation_matrix(phi, theta, psi) @ [0.0, 0.0, 1.0]
    np.testing.assert_allclose(frames.ned_to_enu(down_ned),
                               frames.matrix_from_quaternion(q) @ [0, 0, -1.0], atol=1e-12)


def test_state_to_enu_velocity_in_body_frame():
    x = np.zeros(12)
    x[3:6] = [1.0, 0.0, -0.5]       # 1 m/s north, climbing 0.5 m/s
    x[8] = math.pi / 2               # facing east
    x[9:12] = [0.1, 0.2, 0.3]
    out = frames.state_to_enu(x)
    np.testing.assert_allclose(out["velocity_world"], [0.0, 1.0, 0.5])
    # Facing east, north is to the left: +y in FLU.
    np.testing.assert_allclose(out["velocity_body"], [0.0, 1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(out["angular_velocity"], [0.1, -0.2, -0.3])


def test_vectorized_yaw_quaternions_match_general_conversion():
    yaws = np.linspace(-3.1, 3.1, 25)
    fast = frames.yaw_ned_to_enu_quaternions(yaws)
    for y, q in zip(yaws, fast):
        np.testing.assert_allclose(q, frames.attitude_ned_to_enu(0.0, 0.0, y), atol=1e-12)


@pytest.mark.parametrize("namespace,expected", [
    ("/quad", ("quad/odom", "quad/base_link")), ("/uav2", ("uav2/odom", "uav2/base_link")),
    ("/", ("odom", "base_link")), ("", ("odom", "base_link"))])
def test_vehicle_frames_carry_the_vehicle_prefix(namespace, expected):
    assert frames.vehicle_frames(namespace) == expected


@pytest.mark.parametrize("seed", range(5))
def test_body_pose_is_the_odometry_mirrors_pose(seed):
    x = np.random.default_rng(seed).normal(size=12)
    translation, rotation = frames.body_pose_enu(x)
    enu = frames.state_to_enu(x)
    np.testing.assert_array_equal(translation, enu["position"])
    np.testing.assert_allclose(rotation, enu["orientation"], atol=1e-15)
    # base_link's +x (FLU forward) is the NED body's forward direction, in ENU.
    forward = frames.ned_to_enu(rotation_matrix(*x[6:9]) @ [1.0, 0.0, 0.0])
    np.testing.assert_allclose(frames.matrix_from_quaternion(rotation) @ [1, 0, 0], forward,
                               atol=1e-12)


def test_the_module_examples_run():
    import doctest

    result = doctest.testmod(frames)
    assert result.failed == 0 and result.attempted >= 1
