"""MpcConfig: the shipped files, validation, soft limits, round trip."""

from __future__ import annotations

import dataclasses
import math

import pytest

from quad_mpc.mpc import MpcConfig
from quad_sim.errors import ConfigError

from .support import FAST, PAPER

def test_config_files_load_and_default_is_fast():
    assert FAST == MpcConfig()
    assert (PAPER.Ts, PAPER.N, PAPER.M) == (0.25, 30, 2)
    assert (FAST.Ts, FAST.N, FAST.M) == (0.02, 30, 30)
    assert MpcConfig.from_mapping(PAPER.to_dict()) == PAPER
    assert MpcConfig.from_mapping(None) == MpcConfig()


@pytest.mark.parametrize("changes,match", [
    ({"N": 0}, r"mpc\.N: must be greater than or equal to 1"),
    ({"M": 0}, r"mpc\.M: must be greater than or equal to 1"),
    ({"N": 5, "M": 6}, "M = 6 must be <= prediction horizon"),
    ({"N": 5.0}, r"mpc\.N: must be a valid integer, got 5\.0"),
    ({"Ts": 0.0}, r"mpc\.Ts: must be greater than 0"),
    ({"time_limit": 0.02}, "time_limit"),
    ({"output_weights": [1.0, -1.0, 1.0, 1.0]}, "output_weights"),
    ({"output_weights": [0.0, 0.0, 0.0, 0.0]}, "at least one"),
    ({"input_weights": [1.0, 1.0]}, r"mpc\.input_weights: .*at least 4 items"),
    ({"velocity_weights": [1.0, 1.0]}, r"mpc\.velocity_weights: .*at least 3 items"),
    ({"input_weights": [0.0] * 4, "input_rate_weights": [0.0, 1.0, 1.0, 1.0]}, "u1 needs"),
    ({"soft_limits": {"roll": [-1, 1]}}, "unknown state"),
    ({"soft_limits": {"phi": [1, -1]}}, "lower < upper"),
    ({"soft_limits": {"phi": [None, None]}}, "at least one"),
    ({"soft_penalty": 0.0}, "soft_penalty"),
    ({"terminal_cost": "yes"}, r"mpc\.terminal_cost: must be a valid boolean"),
    ({"fallback_steps": -1}, "fallback_steps"),
    ({"max_iter": 0}, "max_iter"),
])
def test_config_validation(changes, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(MpcConfig(), **changes)


def test_from_mapping_rejects_unknown_keys_listing_allowed():
    with pytest.raises(ConfigError, match=r"mpc\.horizon: unknown key 'horizon'.*allowed: Ts, N, M"):
        MpcConfig.from_mapping({"horizon": 30})


def test_soft_limits_are_normalised():
    cfg = MpcConfig(soft_limits={"theta": [-0.2, 0.3], "z": [None, 0.0]})
    assert cfg.soft_limits == (("z", -math.inf, 0.0), ("theta", -0.2, 0.3))
    assert cfg.to_dict()["soft_limits"] == {"z": [None, 0.0], "theta": [-0.2, 0.3]}
    assert MpcConfig.from_mapping(cfg.to_dict()) == cfg
