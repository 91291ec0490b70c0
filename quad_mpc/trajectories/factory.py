"""Building any trajectory from a plain mapping (scenario YAML): the family registry."""

from __future__ import annotations

import os
from typing import Any, Mapping

from quad_mpc.trajectories.base import Trajectory
from quad_mpc.trajectories.circle import Circle
from quad_mpc.trajectories.complex_helix import ComplexHelix
from quad_mpc.trajectories.figure_eight import FigureEight
from quad_mpc.trajectories.helix import Helix
from quad_mpc.trajectories.lissajous import Lissajous
from quad_mpc.trajectories.base import SampledTrajectory
from quad_mpc.trajectories.setpoint import Hover, Setpoint, SetpointSequence
from quad_mpc.trajectories.waypoints import Waypoints
from quad_sim.errors import ConfigError

TRAJECTORY_TYPES: dict[str, type[Trajectory]] = {
    cls.TYPE: cls for cls in (Circle, Helix, ComplexHelix, Setpoint, Hover, SetpointSequence,
                              FigureEight, Lissajous, Waypoints, SampledTrajectory)
}
"""Spec ``type`` -> class, for :func:`make_trajectory`."""


def make_trajectory(spec: Mapping[str, Any] | Trajectory,
                    base_dir: str | os.PathLike | None = None) -> Trajectory:
    """Build a trajectory from a spec mapping (scenario YAML) or return a Trajectory unchanged.

    Parameters
    ----------
    spec : mapping
        ``{"type": <one of TRAJECTORY_TYPES>, <parameters of that class>...}``, e.g.
        ``{"type": "circle", "radius": 1.0, "omega": 0.1, "altitude": 4.0}`` or
        ``{"type": "waypoints", "file": "path.yaml"}``. Missing parameters take the defaults
        (the paper's values for circle, helix, complex_helix and setpoint).
    base_dir : path, optional
        Folder that relative waypoint ``file`` paths are resolved against.

    Raises
    ------
    ConfigError
        Unknown type or key, wrong lengths, non-finite values, non-increasing times...
    """
    if isinstance(spec, Trajectory):
        return spec
    if not isinstance(spec, Mapping):
        raise ConfigError(f"a trajectory spec must be a mapping with a 'type' key, got "
                          f"{type(spec).__name__}")
    if "type" not in spec:
        raise ConfigError(f"trajectory spec lacks 'type'; known types: {sorted(TRAJECTORY_TYPES)}")
    kind = spec["type"]
    if kind not in TRAJECTORY_TYPES:
        raise ConfigError(f"unknown trajectory type {kind!r}; known types: "
                          f"{sorted(TRAJECTORY_TYPES)}")
    params = {k: v for k, v in spec.items() if k != "type"}
    try:
        return TRAJECTORY_TYPES[kind].from_mapping(params, base_dir)
    except TypeError as exc:  # e.g. a wrong container type deep inside
        raise ConfigError(f"bad parameters for trajectory type {kind!r}: {exc}") from None
