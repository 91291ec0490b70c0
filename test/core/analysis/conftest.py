"""Fixtures of the quad_mpc.analysis tests: the offset bag (constant position error)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from quad_sim.params import VehicleParams
from synthetic_runs import OFFSET, REF_DT, REF_POS, STATE_NS, analytic_reference, \
    reference_msg, stamp, write_run


@pytest.fixture(scope="module")
def offset_bag(tmp_path_factory) -> Path:
    t = STATE_NS * 1e-9
    positions = analytic_reference(t) + OFFSET
    lower = [0.0, -20.0, -20.0, -1.0]
    upper = [12.0, 20.0, 20.0, 1.0]
    hover = VehicleParams().hover_thrust
    # every 10th command saturates u1 at its upper bound
    controls = [(int(ns), [upper[0] if k % 10 == 0 else hover, 0.5, -0.5, 0.01])
                for k, ns in enumerate(STATE_NS)]
    statuses = [{"header": {"stamp": stamp(int(ns))}, "mode": 2 if k % 4 == 3 else 0,
                 "solver_status": "solved" if k % 4 != 3 else "maximum iterations reached",
                 "solve_time": 1e-3 * (1 + k % 5), "step_time": 2e-3, "iterations": k % 7,
                 "fallback": k % 4 == 3, "clipped": k % 10 == 0,
                 "solver_failures_total": k // 4, "fallbacks_total": (k + 1) // 4}
                for k, ns in enumerate(STATE_NS)]
    config = {"input_bounds_lower": json.dumps(lower), "input_bounds_upper": json.dumps(upper),
              "scenario": "line", "seed": "3"}
    return write_run(tmp_path_factory.mktemp("runs") / "offset", STATE_NS, positions,
                     [reference_msg(1, REF_POS, REF_DT)], controls, statuses, config)
