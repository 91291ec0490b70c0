"""The live view's geometry: the '+' body from the arm length, path decimation, the trail."""

import numpy as np
import pytest

from quad_mpc.topics import TOPICS
from quad_mpc.viewer.scene import CHANNELS, Trail, body_geometry, decimate
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams


def test_rotors_sit_on_the_arms_in_the_plus_configuration():
    l = VehicleParams().arm_length
    g = body_geometry(l)
    # FLU: rotor 1 front (+x), 2 right (-y), 3 back (-x), 4 left (+y), all at the arm length.
    np.testing.assert_allclose(g.rotors, [[l, 0, 0], [0, -l, 0], [-l, 0, 0], [0, l, 0]])
    np.testing.assert_allclose(np.linalg.norm(g.rotors, axis=1), l)
    np.testing.assert_allclose(g.arms[0], [[l, 0, 0], [-l, 0, 0]])
    np.testing.assert_allclose(g.arms[1], [[0, -l, 0], [0, l, 0]])
    # Neighbouring discs do not overlap (centres sqrt(2) l apart).
    assert 2 * g.rotor_radius < np.sqrt(2) * l


def test_geometry_scales_with_the_arm_length():
    np.testing.assert_allclose(body_geometry(0.5).rotors, body_geometry(0.25).rotors * 2)


@pytest.mark.parametrize("arm,radius,match", [(0.0, None, "arm_length"),
                                              (float("nan"), None, "arm_length"),
                                              (0.2, 0.3, "rotor_radius"),
                                              (0.2, -0.1, "rotor_radius")])
def test_bad_lengths_are_refused(arm, radius, match):
    with pytest.raises(ConfigError, match=match):
        body_geometry(arm, radius)


def test_decimate_keeps_ends_and_bound():
    pts = np.random.default_rng(0).normal(size=(1001, 3))
    keep = decimate(pts, 100)
    assert len(keep) <= 100 and keep[0] == 0 and keep[-1] == 1000
    assert np.all(np.diff(keep) > 0)
    np.testing.assert_array_equal(decimate(pts[:50], 100), np.arange(50))
    with pytest.raises(ConfigError):
        decimate(pts, 1)


def test_trail_spacing_bound_and_head():
    trail = Trail(spacing=0.1, max_points=8)
    xs = np.linspace(0.0, 10.0, 1001)                 # 0.01 m apart
    for x in xs:
        trail.append([x, 0.0, 0.0])
    pts = trail.points()
    assert len(pts) <= 8 + 1
    assert pts[0, 0] == 0.0 and pts[-1, 0] == 10.0    # whole flight, up to the vehicle
    assert np.all(np.diff(pts[:, 0]) > 0)
    trail.clear()
    assert trail.points().shape == (0, 3)


def test_trail_rejects_bad_settings():
    with pytest.raises(ConfigError):
        Trail(spacing=-1.0)
    with pytest.raises(ConfigError):
        Trail(max_points=2)


def test_channels_reuse_the_topic_table():
    for role in ("reference_path", "predicted_path", "setpoint", "control", "status"):
        assert CHANNELS[role] == TOPICS[role]
    assert len(set(CHANNELS.values())) == len(CHANNELS)
