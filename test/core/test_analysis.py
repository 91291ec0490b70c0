"""quad_mpc.analysis and the analyze tool on synthetic bags with hand-computable figures."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_mpc import analysis, metrics
from quad_mpc.bag import BagError, BagWriter, message_encoder
from quad_mpc.tools import analyze
from quad_mpc.trajectories import SampledTrajectory
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

REPO = Path(__file__).resolve().parents[2]
PATHS = [str(REPO), sys.prefix]
NS = 1_000_000_000
DT_NS = 10_000_000  # state period 10 ms
OFFSET = np.array([0.1, -0.2, 0.3])  # constant position error [m]


def stamp(ns: int) -> dict:
    return {"sec": ns // NS, "nanosec": ns % NS}


def reference_msg(revision: int, positions: np.ndarray, dt: float, start_ns: int = 0,
                  effective: float = 0.0, t0: float = 0.0, name: str = "line") -> dict:
    return {"header": {"stamp": stamp(start_ns), "frame_id": "world_ned"},
            "start_time": stamp(start_ns), "revision": revision, "effective_time": effective,
            "name": name, "t0": t0, "dt": dt,
            "x": positions[:, 0], "y": positions[:, 1], "z": positions[:, 2],
            "yaw": np.zeros(len(positions))}


def write_run(path: Path, state_ns: np.ndarray, positions: np.ndarray, references: list[dict],
              controls: list[tuple[int, list[float]]] = (), statuses: list[dict] = (),
              run_config: dict | None = None) -> Path:
    enc = {key: message_encoder(type_name, PATHS)
           for key, (_topic, type_name) in analysis.TOPICS.items()}
    with BagWriter(path, search_paths=PATHS, chunk_size=8192) as writer:
        for topic, type_name in analysis.TOPICS.values():
            writer.add_topic(topic, type_name)
        if run_config is not None:
            writer.add_metadata("run_config", run_config)
        log = 1_000 * NS  # wall clock of the recording, unrelated to the stamps
        for ref in references:
            writer.write("/quad/reference", enc["reference"](ref), log)
        for ns, p in zip(state_ns, positions, strict=True):
            writer.write("/quad/state", enc["state"](
                {"header": {"stamp": stamp(int(ns)), "frame_id": "world_ned"},
                 "position": {"x": p[0], "y": p[1], "z": p[2]}}), log + int(ns))
        for ns, u in controls:
            writer.write("/quad/control", enc["control"](
                {"header": {"stamp": stamp(ns)}, "u1": u[0], "u2": u[1], "u3": u[2],
                 "u4": u[3]}), log + ns + 1)
        for status in statuses:
            writer.write("/quad/mpc/status", enc["status"](status),
                         log + status["header"]["stamp"]["sec"] * NS
                         + status["header"]["stamp"]["nanosec"] + 2)
    return path


# A line x = 0.5 tau for tau in [0, 10] s (10 Hz grid), then held; y = 0; z = -4.
REF_DT = 0.1
REF_TAU = np.arange(101) * REF_DT
REF_POS = np.column_stack([0.5 * REF_TAU, np.zeros(101), np.full(101, -4.0)])
STATE_NS = np.arange(1200) * DT_NS  # 0 .. 11.99 s: the last 2 s after the end of the line


def analytic_reference(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.5 * np.clip(t, 0.0, 10.0), np.zeros(t.size),
                            np.full(t.size, -4.0)])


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


def test_constant_offset_gives_hand_computed_rmse(offset_bag):
    result = analysis.compute(offset_bag)
    data = result.to_json()
    t = STATE_NS * 1e-9
    ref = analytic_reference(t)
    for i, axis in enumerate("xyz"):
        m = data["tracking"][axis]
        assert m["rmse"] == pytest.approx(abs(OFFSET[i]), rel=1e-9)
        assert m["max_abs_error"] == pytest.approx(abs(OFFSET[i]), rel=1e-9)
        assert m["mean_error"] == pytest.approx(OFFSET[i], rel=1e-9)
        if axis != "y":  # the y reference is 0: checked below
            rms = math.sqrt(np.mean(ref[:, i] ** 2))
            assert m["nrmse_rms_pct"] == pytest.approx(100 * abs(OFFSET[i]) / rms, rel=1e-9)
    assert data["tracking"]["x"]["nrmse_range_pct"] == pytest.approx(100 * 0.1 / 5.0)
    assert data["tracking"]["y"]["nrmse_rms_pct"] is None  # reference y is 0: n/a
    assert data["tracking"]["z"]["nrmse_range_pct"] is None  # constant altitude: n/a
    assert data["tracking"]["xyz"]["rmse"] == pytest.approx(np.linalg.norm(OFFSET))
    assert data["window"]["samples"] == 1200 and data["window"]["t_last"] == 11.99
    assert data["duration"]["sim"] == pytest.approx(11.99)
    assert data["reference"] == {"messages": 1, "revisions_used": [1], "name": "line"}
    # x is not constant -> no step figures; y and z are constant but start off by >= 1 cm
    assert data["step"]["x"] is None
    assert data["step"]["z"]["step_size"] == pytest.approx(-0.3)
    assert data["step"]["z"]["settling_time"] is None  # never gets there
    assert not result.truncated and data["warnings"] == []
    assert data["run_config"]["scenario"] == "line"


def test_controls_and_solver_figures(offset_bag):
    data = analysis.compute(offset_bag).to_json()
    c = data["control"]
    assert c["samples"] == 1200 and c["bounds"]["source"] == "run_config"
    assert c["bounds"]["upper"] == [12.0, 20.0, 20.0, 1.0]
    assert c["u1"]["at_upper_fraction"] == pytest.approx(0.1)
    assert c["u1"]["at_lower_fraction"] == 0.0 and c["u1"]["outside_fraction"] == 0.0
    assert c["u2"]["rms"] == pytest.approx(0.5) and c["u4"]["max_abs"] == pytest.approx(0.01)
    # effort of u2 = integral |0.5 - 0| dt over 11.99 s (zero-order hold)
    assert c["u2"]["effort"] == pytest.approx(0.5 * 11.99)
    s = data["solver"]
    assert s["n"] == 1200
    assert s["status_counts"] == {"solved": 900, "maximum iterations reached": 300}
    assert s["mode_counts"] == {"mpc": 900, "fallback_lqr": 300}
    assert s["fallback_count"] == 300 and s["fallback_fraction"] == pytest.approx(0.25)
    assert s["solve_time"]["max"] == pytest.approx(5e-3)
    assert s["solve_time"]["p50"] == pytest.approx(3e-3)
    assert s["clipped_count"] == 120 and s["iterations"]["max"] == 6
    assert s["totals"] == {"solver_failures": 1199 // 4, "fallbacks": 1200 // 4,
                           "rejected_inputs": 0}


def test_identical_to_the_in_process_computation(offset_bag):
    """The bag path evaluates the reference exactly like the in-process path would."""
    result = analysis.compute(offset_bag, start=1.0, end=9.0)
    t = STATE_NS * 1e-9
    positions = analytic_reference(t) + OFFSET
    traj = SampledTrajectory(0.0, REF_DT, REF_POS, np.zeros(101))
    ref = traj.sample_many(t).position
    sel = (t >= 1.0) & (t <= 9.0)
    expected = metrics.tracking_metrics(t[sel], positions[sel], ref[sel])
    assert result.to_json()["tracking"] == expected
    assert np.array_equal(result.reference, ref[sel])
    assert np.array_equal(analysis.reference_at(STATE_NS, traj, 0), ref)
    assert result.to_json()["window"]["samples"] == int(np.count_nonzero(sel))


def test_settling_time_and_overshoot_of_a_setpoint_step(tmp_path):
    tau_c = 0.5  # first-order response time constant [s]
    t = STATE_NS * 1e-9
    target = np.array([1.0, 0.0, -4.0])
    y0 = np.array([0.0, 0.0, 0.0])
    positions = target + (y0 - target) * np.exp(-t / tau_c)[:, None]
    # x overshoots: 1 - exp(-t/tau) (1 + 2 sin ...) style is hard to settle by hand; instead an
    # explicit overshoot on x: + 0.2 * t exp(1 - t) peaks at t = 1 s with 0.2
    positions[:, 0] += 0.2 * t * np.exp(1.0 - t)
    ref = np.tile(target, (2, 1))
    bag = write_run(tmp_path / "step", STATE_NS, positions, [reference_msg(0, ref, 1.0)])
    data = analysis.compute(bag).to_json()
    z = data["step"]["z"]
    assert z["step_size"] == pytest.approx(-4.0) and z["overshoot_pct"] == 0.0
    # |e| = 4 exp(-t/tau) <= 0.02 * 4  <=>  t >= tau ln 50 (sampled every 10 ms, interpolated)
    assert z["settling_time"] == pytest.approx(tau_c * math.log(50.0), abs=1e-3)
    x = data["step"]["x"]
    s = 1.0 - np.exp(-t / tau_c) + 0.2 * t * np.exp(1.0 - t)
    assert x["overshoot_pct"] == pytest.approx(100 * (s.max() - 1.0))
    assert data["step"]["y"] is None  # y starts on its reference: no step
    assert data["control"] is None and data["solver"] is None
    assert any("no /quad/control" in w for w in data["warnings"])


def test_latest_effective_revision_is_used(tmp_path):
    state_ns = np.arange(1000) * DT_NS  # 0 .. 9.99 s
    positions = np.zeros((1000, 3))
    zero = np.zeros((2, 3))
    shifted = zero + [0.0, 1.0, 0.0]
    refs = [reference_msg(1, zero, 1.0),
            reference_msg(2, shifted, 1.0, effective=5.0),
            # a lower revision published later never replaces revision 2
            reference_msg(0, zero + [0.0, 7.0, 0.0], 1.0)]
    bag = write_run(tmp_path / "revs", state_ns, positions, refs)
    data = analysis.compute(bag).to_json()
    assert data["tracking"]["y"]["rmse"] == pytest.approx(math.sqrt(0.5))
    assert data["tracking"]["x"]["rmse"] == 0.0
    assert data["reference"]["revisions_used"] == [1, 2]
    # revision effective only from 5 s in a bag whose reference starts at 2 s of ROS time
    late = [reference_msg(4, shifted, 1.0, start_ns=2 * NS)]
    data = analysis.compute(write_run(tmp_path / "late", state_ns, positions, late)).to_json()
    assert data["window"]["samples"] == 800 and data["window"]["t_first"] == 2.0
    assert data["window"]["samples_without_reference"] == 200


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


def test_report_text_lists_every_section(offset_bag):
    text = analysis.format_report(analysis.compute(offset_bag))
    for needle in ("RMSE [m]", "NRMSE rms %", "controls (1200 samples", "solver: 1200 steps",
                   "fallback_lqr 300", "n/a"):
        assert needle in text


# ------------------------------------------------------------------------------ analyze CLI
def test_analyze_json_plots_and_exit_codes(offset_bag, tmp_path, capsys):
    out = tmp_path / "report.json"
    plots = tmp_path / "plots"
    code = analyze.main([str(offset_bag), "--json", "--json-out", str(out), "--plots",
                         str(plots), "--start", "0.5"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    printed = json.loads(captured.out)
    assert printed == json.loads(out.read_text())
    assert printed["schema"] == analysis.JSON_SCHEMA and printed["window"]["start"] == 0.5
    assert sorted(p.name for p in plots.iterdir()) == [
        "controls.png", "solve_times.png", "tracking.png", "trajectory_3d.png"]
    assert all(p.stat().st_size > 1000 for p in plots.iterdir())

    assert analyze.main([str(offset_bag)]) == 0
    assert "tracking" in capsys.readouterr().out

    for argv in ([str(tmp_path / "missing")], [str(out)], [str(offset_bag), "--start", "x"],
                 [str(offset_bag), "--start", "50"]):
        assert analyze.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.strip().splitlines()[-1].startswith("analyze: ")
        assert "Traceback" not in err
