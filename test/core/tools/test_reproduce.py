"""reproduce's report: computed sentences, labels, figures and the bugs it used to have
(setpoint at its own start, relative waypoint files, "every row went through ROS")."""

from __future__ import annotations

import copy
import os

import pytest

from quad_mpc.bag.provenance import collect
from quad_mpc.scenario import Scenario
from quad_mpc.tools.reproduce import Case, run_case, variant
from quad_mpc.tools.reproduce.figures import sweep_figures
from quad_mpc.tools.reproduce.report import (claim_fig3, claim_paths, claim_ratio,
                                             claim_under_5, write_report, yaw_authority_pct)

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    circle = Scenario.load("circle")
    step = Scenario.load("step")
    cases = [Case(variant(circle, f"circle_{p}_dist", p, 0.1, duration=12.0), "table2",
                  {"trajectory": "circle", "preset": p, "disturbance": True}, ros=False)
             for p in ("paper", "fast")]
    cases += [Case(variant(step, f"d{d}", "paper", d, duration=10.0), "fig3",
                   {"disturbance": d, "preset": "paper"}, ros=False) for d in (0.1, 1.0)]
    cases += [Case(variant(step, f"N{n}", "paper", 0.0, {"N": n}, duration=20.0), "fig2",
                   {"N": n, "preset": "paper"}, ros=False) for n in (10, 20, 30)]
    return out, [run_case(c, out) for c in cases]


def test_runs_are_labelled_in_process_and_figures_exist(records):
    out, recs = records
    assert all(r["path"] == "in-process" and not r["error"] for r in recs)
    text = claim_paths(recs)
    assert "ran in process" in text and "ROS graph" not in text.split("ran in process")[0]
    for name in recs[0]["figures"].values():
        data = (out / "figures" / name).read_bytes()
        assert data[:8] == PNG and len(data) > 20_000


def test_sweep_figures_mark_the_lost_run(records):
    out, recs = records
    lost = {r["name"]: r["verdict"]["level"] for r in recs if r["group"] == "fig2"}
    assert lost["N10"] == "lost"
    figs = sweep_figures(recs, out / "figures", "nrmse_rms_pct")
    assert set(figs) == {"fig2", "fig3"}
    for name in figs.values():
        assert (out / "figures" / name).stat().st_size > 20_000


def test_sentences_follow_the_results(records):
    _, recs = records
    before = claim_under_5(recs)
    changed = copy.deepcopy(recs)
    changed[0]["tracking"]["x"]["nrmse_rms_pct"] = 42.0
    after = claim_under_5(changed)
    assert before != after and "42.00 %" in after and "does not hold" in after
    changed[0]["tracking"]["x"]["rmse"] = changed[1]["tracking"]["x"]["rmse"] / 2
    assert "worse on 1" in claim_ratio(changed) and claim_ratio(changed) != claim_ratio(recs)
    pct = yaw_authority_pct(recs)
    assert pct == pytest.approx(100 / (2 * 7.5e-7 * 848 ** 2), rel=1e-3)
    assert f"{pct:.0f} % of the yaw authority" in claim_fig3(recs)


def test_report_labels_quick_and_user_runs(records, tmp_path):
    _, recs = records
    prov = collect({"x": 1})
    text = write_report(tmp_path, recs, 1.0, prov, quick=True).read_text()
    assert "Quick mode" in text and "## Table 2" not in text
    assert prov["git_revision"][:12] in text and prov["config_hash"] in text
    user = [dict(recs[0], group="user", name="mine")]
    text = write_report(tmp_path, user, 1.0, prov).read_text()
    assert "your scenarios" in text and "Paper configuration" not in text
    assert "went through the ROS graph" not in text


def test_a_setpoint_run_that_starts_at_its_setpoint_completes(tmp_path):
    s = Scenario.from_mapping({"name": "at_setpoint", "duration": 3.0,
                               "controller": {"preset": "paper"},
                               "plant": {"initial_state": [0, 0, -2] + [0] * 9},
                               "trajectory": {"type": "setpoint", "position": [0, 0, -2]}})
    rec = run_case(Case(s, "user", ros=False), tmp_path)
    assert not rec["error"], rec["error"]
    assert rec["verdict"]["level"] == "ok"


def test_a_relative_waypoint_file_is_read_next_to_its_scenario(tmp_path, monkeypatch):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "wp.yaml").write_text("waypoints:\n  - {t: 0, position: [0, 0, -1]}\n"
                                    "  - {t: 5, position: [1, 0, -1]}\n")
    (folder / "s.yaml").write_text("name: wp\nduration: 5\n"
                                   "trajectory: {type: waypoints, file: wp.yaml}\n")
    monkeypatch.chdir(tmp_path)                       # not the scenario's folder
    s = Scenario.load(os.path.join("mine", "s.yaml"))
    assert s.trajectory["file"] == str(folder / "wp.yaml")


def test_a_fleet_file_is_one_case_with_a_record_per_vehicle(tmp_path):
    from quad_mpc.tools.reproduce import build_cases, run_fleet_case

    path = tmp_path / "two.yaml"
    path.write_text("name: two\nduration: 1.0\ncontroller: {preset: paper}\n"
                    "trajectory: {type: setpoint, position: [0, 0, -1]}\n"
                    "fleet:\n  a: {}\n  b: {trajectory: {position: [1, 0, -1]}, seed: 4}\n")
    (case,) = build_cases(False, False, [str(path)])
    case.ros = False
    recs = run_fleet_case(case, tmp_path, figures=False)
    assert [(r["name"], r["namespace"], r["fleet"]) for r in recs] == [
        ("two_a", "/a", "two"), ("two_b", "/b", "two")]
    assert all(not r["error"] and r["verdict"]["level"] in ("ok", "degraded") for r in recs)
    assert recs[0]["tracking"]["x"]["rmse"] != recs[1]["tracking"]["x"]["rmse"]


@pytest.mark.parametrize("jobs", [0, 1, 2, 5])
def test_flights_use_private_domains_never_the_callers(jobs):
    from quad_mpc.tools.reproduce.cli import ros_domains

    for _ in range(20):
        domains = ros_domains("private", jobs, "7")
        assert len(domains) == max(1, jobs) == len(set(domains))
        assert all(isinstance(d, int) and 1 <= d <= 232 and d != 7 for d in domains)


def test_flights_on_the_callers_domain_or_a_chosen_one():
    from quad_mpc.tools.reproduce.cli import ros_domains

    assert ros_domains("caller", 1, "17") == [17]
    assert ros_domains("caller", 1, "") == [0]
    assert ros_domains("40", 3, "17") == [40, 41, 42]


@pytest.mark.parametrize("choice, jobs, caller, says", [
    ("caller", 2, "3", "one run at a time"), ("mine", 1, "", "expected caller, private"),
    ("232", 2, "", "out of range"), ("-1", 1, "", "out of range"),
    ("caller", 1, "x", "not a number")])
def test_a_wrong_domain_choice_is_one_line(choice, jobs, caller, says):
    from quad_mpc.tools.reproduce.cli import ros_domains

    with pytest.raises(ValueError, match=says):
        ros_domains(choice, jobs, caller)


def test_reproduce_refuses_a_wrong_domain_with_exit_2(capsys):
    from quad_mpc.tools.reproduce.cli import main

    assert main(["--ros-domain", "999", "--no-sweeps", "--quick"]) == 2
    assert "out of range" in capsys.readouterr().err
