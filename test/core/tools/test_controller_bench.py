"""controller-bench: the table of a small suite, flown in this process."""

import csv

from quad_mpc.tools.controller_bench.cli import COLUMNS, main
from quad_mpc.tools.controller_bench.suite import CONDITIONS, TRAJECTORIES, cells


def test_suite_covers_every_trajectory_and_condition_per_controller():
    todo = cells(["pid", "lqr"], 5.0)
    assert len(todo) == 2 * len(TRAJECTORIES) * len(CONDITIONS)
    step = next(c for c in todo if c.trajectory == "step")
    assert step.mapping["plant"]["initial_state"] == [0.0] * 12
    circle = next(c for c in todo if c.trajectory == "circle")
    assert circle.mapping["plant"]["initial_state"][0:3] == [0.0, 1.0, -4.0]


def test_wind_and_mismatch_are_separate_conditions():
    todo = cells(["pid"], 5.0, trajectories=["circle"])
    plants = {c.condition: c.mapping["plant"] for c in todo}
    assert list(plants) == ["nominal", "wind", "mismatch", "wind+mismatch"]
    assert "external" not in plants["nominal"] and "mismatch" not in plants["nominal"]
    assert "external" in plants["wind"] and "mismatch" not in plants["wind"]
    assert "external" not in plants["mismatch"] and plants["mismatch"]["mismatch"]["mass"] == 1.2
    assert plants["wind+mismatch"]["external"] == plants["wind"]["external"]
    assert plants["wind+mismatch"]["mismatch"] == plants["mismatch"]["mismatch"]


def test_quick_bench_writes_one_table(tmp_path, capsys):
    rc = main(["--controllers", "pid,lqr", "--quick", "--jobs", "0", "--duration", "1.0",
               "--out", str(tmp_path)])
    assert rc == 0
    rows = list(csv.DictReader((tmp_path / "controller_bench.csv").open()))
    assert [r["controller"] for r in rows] == ["pid", "pid", "lqr", "lqr"]
    assert tuple(rows[0]) == COLUMNS
    assert all(r["verdict"] in ("ok", "degraded") and float(r["step_p99_ms"]) > 0
               for r in rows)
    md = (tmp_path / "controller_bench.md").read_text()
    assert "## Per controller" in md and "| pid | 2 |" in md
    assert (tmp_path / "controller_bench_nrmse.png").stat().st_size > 1000


def test_unknown_controller_is_one_line(tmp_path, capsys):
    assert main(["--controllers", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown controller 'nope'" in err and "pid" in err and err.count("\n") == 1


def test_unknown_condition_is_one_line(tmp_path, capsys):
    assert main(["--controllers", "pid", "--conditions", "storm", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown condition 'storm'" in err and "wind+mismatch" in err and err.count("\n") == 1
