"""quad_mpc.analysis.extract: bag -> RunData, and the bags it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from quad_mpc import analysis
from quad_mpc.bag import BagWriter, message_encoder
from quad_mpc.bag.errors import BagError
from quad_sim.errors import ConfigError
from synthetic_runs import PATHS, REF_POS, reference_msg, write_run


def test_unusable_bags_and_windows(tmp_path, offset_bag):
    with BagWriter(tmp_path / "nostate", search_paths=PATHS) as writer:
        writer.add_topic("/quad/reference", "quad_msgs/msg/ReferenceTrajectory")
        writer.write("/quad/reference", message_encoder(
            "quad_msgs/msg/ReferenceTrajectory", PATHS)(reference_msg(1, REF_POS, 0.1)), 5)
    with pytest.raises(BagError, match="no /quad/state messages"):
        analysis.compute(tmp_path / "nostate")
    with BagWriter(tmp_path / "wrongtype", search_paths=PATHS) as writer:
        writer.add_topic("/quad/state", "geometry_msgs/msg/PoseStamped")
    with pytest.raises(BagError, match="expected quad_msgs/msg/QuadState"):
        analysis.compute(tmp_path / "wrongtype")
    with pytest.raises(ConfigError, match="no /quad/state sample"):
        analysis.compute(offset_bag, start=100.0)
    with pytest.raises(ConfigError, match="after --end"):
        analysis.compute(offset_bag, start=5.0, end=1.0)


def test_states_are_sorted_deduplicated_and_filtered(tmp_path):
    state_ns = np.array([3, 1, 2, 2, 0, 4]) * 10_000_000
    positions = np.array([[3.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [9.0, 0, 0], [0.0, 0, 0],
                          [np.nan, 0, 0]])
    controls = [(20_000_000, [1.0, 0.0, 0.0, 0.0]), (10_000_000, [2.0, 0.0, 0.0, np.inf])]
    statuses = [{"header": {"stamp": {"sec": 0, "nanosec": ns}}, "solve_time": 1e-3,
                 "mode": 2, "fallback": True, "solver_failures_total": 4}
                for ns in (20_000_000, 10_000_000)]
    bag = write_run(tmp_path / "messy", state_ns, positions, [reference_msg(1, REF_POS, 0.1)],
                    controls, statuses)
    run = analysis.extract(bag)
    assert run.t_ns.tolist() == [0, 10_000_000, 20_000_000, 30_000_000]
    assert run.states.shape == (4, 12) and run.states[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert any("non-finite position" in w for w in run.warnings)
    assert any("repeated header.stamp" in w for w in run.warnings)
    assert run.control_messages == 2 and run.control_t.tolist() == [0.02]
    assert any("non-finite input" in w for w in run.warnings)
    # the status log keeps the recorded order; totals come from the last entry
    assert run.status.t.tolist() == [0.02, 0.01] and run.status.mode.tolist() == [2, 2]
    assert run.status.solver_status == ["none", "none"]
    assert run.status.totals == {"solver_failures": 4, "fallbacks": 0, "rejected_inputs": 0}
    assert run.bounds_source == "paper" and run.reference_messages == 1
    assert [r.revision for r in run.references] == [1]
    assert run.source.counts["/quad/state"] == 6 and not run.source.truncated
