"""Foxglove messages of the live view encode what they were given (decoded from the wire)."""

import numpy as np

from foxglove_ws import fields, frame_transforms
from quad_mpc import frames
from quad_mpc.viewer import messages as fm
from quad_mpc.viewer.scene import body_geometry


def test_frame_transform_round_trip():
    x = np.zeros(12)
    x[:3] = (1.0, 2.0, -3.0)
    x[6:9] = (0.1, -0.2, 0.3)
    enu = frames.state_to_enu(x)
    msg = fm.frame_transform(1_500_000_001, frames.WORLD_ENU, frames.BODY_FLU,
                             enu["position"], enu["orientation"])
    (tf,) = frame_transforms(msg.encode())
    assert tf["t_ns"] == 1_500_000_001
    assert (tf["parent"], tf["child"]) == ("map", "base_link")
    np.testing.assert_allclose(tf["translation"], [2.0, 1.0, 3.0])     # ENU of NED (1, 2, -3)
    np.testing.assert_allclose(tf["rotation"], enu["orientation"])


def test_body_scene_has_two_arms_and_four_rotors():
    scene = fields(fm.body_scene(body_geometry(0.23), "base_link", 0, "body").encode())
    (entity,) = [fields(e) for e in scene[2]]             # SceneUpdate.entities = 2
    assert entity[3] == [b"body"] and entity[2] == [b"base_link"]
    assert len(entity[10]) == 4                          # cylinders
    (arms,) = entity[11]                                 # lines
    assert len(fields(arms)[5]) == 4                     # LineList: 2 segments = 4 points
