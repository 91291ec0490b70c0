"""quad_mpc.analysis.report and the analyze tool that prints it."""

from __future__ import annotations

import json

from quad_mpc import analysis
from quad_mpc.tools import analyze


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
