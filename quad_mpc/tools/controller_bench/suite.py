"""The controller benchmark's standard suite: trajectories x conditions, as scenario mappings.

Trajectories: the paper's circle, helix and complex helix and its step to (3, 2, -5); a
figure-eight (size 2 m) at two speeds and a circle (radius 2 m) at two speeds. Conditions:
each trajectory with and without wind and with and without model mismatch, the full 2 x 2:
``nominal`` (the exact model, no disturbance), ``wind`` (a constant 0.3/0.2 N horizontal wind
force), ``mismatch`` (true mass x 1.2 and inertia x 1.2; the controller keeps the nominal
model) and ``wind+mismatch`` (both). Every run starts at rest on the reference's first point
(the step: at the origin, as the paper's), uses the ``fast`` preset's control period and
estimator, and lasts ``duration`` seconds.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

#: name -> trajectory section.
TRAJECTORIES: dict[str, dict[str, Any]] = {
    "circle": {"type": "circle"},
    "helix": {"type": "helix"},
    "complex_helix": {"type": "complex_helix"},
    "step": {"type": "setpoint", "position": [3.0, 2.0, -5.0]},
    "figure_eight_slow": {"type": "figure_eight", "size": 2.0, "omega": 0.3},
    "figure_eight_fast": {"type": "figure_eight", "size": 2.0, "omega": 0.6},
    "circle_2m_slow": {"type": "circle", "radius": 2.0, "omega": 0.3},
    "circle_2m_fast": {"type": "circle", "radius": 2.0, "omega": 0.6},
}
#: name -> plant section overrides.
_WIND = {"external": [{"kind": "constant", "force": [0.3, 0.2, 0.0]}]}
_MISMATCH = {"mismatch": {"mass": 1.2, "inertia": 1.2}}
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "wind": _WIND,
    "mismatch": _MISMATCH,
    "wind+mismatch": {**_WIND, **_MISMATCH},
}
#: The quick suite: the paper's circle nominal and its step with wind and mismatch.
QUICK = (("circle", "nominal"), ("step", "wind+mismatch"))


@dataclass(frozen=True)
class Cell:
    """One benchmark cell flown by one controller."""

    controller: str
    trajectory: str
    condition: str
    mapping: dict[str, Any]

    @property
    def name(self) -> str:
        return f"{self.controller}-{self.trajectory}-{self.condition}".replace("+", "_")


def _start(trajectory: dict[str, Any]) -> list[float]:
    """At rest on the reference's first point (a setpoint: at the origin)."""
    import numpy as np

    if trajectory["type"] == "setpoint":
        return [0.0] * 12
    from quad_mpc.trajectories import make_trajectory

    s = make_trajectory(trajectory).sample_many(np.array([0.0]))
    state = [0.0] * 12
    state[0:3] = [float(v) for v in s.position[0]]
    state[8] = float(s.yaw[0])
    return state


def cells(controllers: list[str], duration: float, quick: bool = False,
          trajectories: list[str] | None = None,
          conditions: list[str] | None = None) -> list[Cell]:
    """The suite's scenario mappings, controller-major (``trajectories``, ``conditions``:
    subsets of :data:`TRAJECTORIES` and :data:`CONDITIONS`, default all)."""
    pairs = list(QUICK) if quick else [(t, c) for t in (trajectories or TRAJECTORIES)
                                       for c in (conditions or CONDITIONS)]
    out = []
    for controller in controllers:
        for traj, cond in pairs:
            trajectory = copy.deepcopy(TRAJECTORIES[traj])
            plant = {"initial_state": _start(trajectory), **copy.deepcopy(CONDITIONS[cond])}
            mapping = {"name": f"{controller}-{traj}-{cond}".replace("+", "_"),
                       "duration": duration, "controller": {"preset": "fast",
                                                            "name": controller},
                       "plant": plant, "trajectory": trajectory}
            out.append(Cell(controller, traj, cond, mapping))
    return out


__all__ = ["CONDITIONS", "Cell", "QUICK", "TRAJECTORIES", "cells"]
