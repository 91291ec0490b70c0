"""Shared by the MPC tests: the shipped configurations, minimal references, a controller."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcController
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant

PARAMS = VehicleParams()
LOWER, UPPER = PARAMS.input_bounds()
CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
PAPER = MpcConfig.from_mapping(yaml.safe_load((CONFIG_DIR / "paper.yaml").read_text())["mpc"])
FAST = MpcConfig.from_mapping(yaml.safe_load((CONFIG_DIR / "fast.yaml").read_text())["mpc"])
#: The fast configuration on the OSQP backend (the shipped one uses DAQP).
FAST_OSQP = dataclasses.replace(FAST, solver="osqp")
# Tight tolerances for the comparisons with closed-form solutions.
EXACT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, scaling=10,
             soft_limits={})


class Samples:
    def __init__(self, position, velocity, acceleration, yaw):
        self.position, self.velocity, self.acceleration, self.yaw = (
            position, velocity, acceleration, yaw)


class Hold:
    """Minimal reference: a constant position and yaw; records the requested times."""

    def __init__(self, position, yaw=0.0):
        self.p = np.asarray(position, dtype=float)
        self.yaw = float(yaw)
        self.times = []

    def sample_many(self, times):
        times = np.asarray(times, dtype=float)
        self.times.append(times)
        n = times.size
        return Samples(np.tile(self.p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)),
                       np.full(n, self.yaw))


class Jump(Hold):
    """Position p0 before t_jump and p1 after."""

    def __init__(self, p0, p1, t_jump):
        super().__init__(p0)
        self.p1 = np.asarray(p1, dtype=float)
        self.t_jump = t_jump

    def sample_many(self, times):
        s = super().sample_many(times)
        s.position[np.asarray(times) >= self.t_jump] = self.p1
        return s


def controller(cfg, ts=None, deterministic=True):
    """An MPC for cfg. Tests are about outcomes, not speed: unless told otherwise each solve is
    bounded by ``max_iter`` only (the controller's deterministic mode, as in lockstep runs),
    so a loaded test machine cannot turn a solve into a time-limit fallback."""
    model = hover_model(PARAMS, cfg.Ts if ts is None else ts)
    ctrl = MpcController(model, cfg, PARAMS)
    ctrl.set_deterministic(deterministic)
    return ctrl


def closed_loop(ctrl, ref, steps, x0=None):
    """Pass-through closed loop on the nonlinear plant (no disturbance)."""
    plant = Plant(PARAMS, dt_internal=ctrl.config.Ts / 10)
    x = np.zeros(12) if x0 is None else np.array(x0, dtype=float)
    out = []
    for k in range(steps):
        res = ctrl.update(k * ctrl.config.Ts, x, ref)
        out.append((x, res))
        x = plant.step(x, res.u, ctrl.config.Ts)
    return out
