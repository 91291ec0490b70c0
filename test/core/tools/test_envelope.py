"""reproduce --envelope: the cells, their verdicts, the outputs and the bad names."""

from __future__ import annotations

import csv
import json

import pytest

from quad_mpc.tools.reproduce import envelope
from quad_mpc.tools.reproduce.cli import main
from quad_mpc.tools.reproduce.envelope import Cell, cell_scenario, run_cell
from quad_sim.errors import ConfigError

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def records():
    # Two periods: the LTV has settled after the first (1 mm at 1 rad/s); the hover MPC
    # flips at 3 rad/s within them (measured 154 deg of tilt).
    return [run_cell(Cell("ltv", 1.0, "nominal"), periods=2),
            run_cell(Cell("hover", 3.0, "mismatched"), periods=2)]


def test_cell_scenarios_follow_the_grid():
    s = cell_scenario(Cell("nmpc", 2.5, "mismatched"))
    assert s.mpc_config().model == "nmpc" and s.preset == "envelope"
    assert s.mismatch == {"mass": 1.25, "inertia": 1.3}
    assert s.build_trajectory().omega == 2.5 and s.duration == pytest.approx(3 * 2.513274, 1e-5)
    hover = cell_scenario(Cell("hover", 1.0, "nominal"))
    assert hover.preset == "fast" and hover.mpc_config().model == "hover" and not hover.mismatch
    grid = envelope.cells()
    assert len(grid) == 30 and grid[0].model == "nmpc" and grid[-1].model == "hover"


@pytest.mark.parametrize("cell,match", [(Cell("mpc9000", 1.0, "nominal"), "mpc.model"),
                                        (Cell("ltv", 1.0, "heavy"), "envelope plant")])
def test_bad_names_are_one_config_error(cell, match):
    with pytest.raises(ConfigError, match=match):
        cell_scenario(cell)


def test_verdicts(records):
    ltv, hover = records
    assert ltv["verdict"] == "tracked" and ltv["max_xy"] < 0.01 and ltv["fallback_steps"] == 0
    assert hover["verdict"] == "lost" and any("flipped" in r for r in hover["reasons"])


def test_outputs(tmp_path, records):
    paths = envelope.write_outputs(tmp_path, records, "reproduce --envelope (test)")
    md = paths["md"].read_text()
    assert "| ltv | nominal |" in md and "tracked" in md and "**lost**" in md
    assert "reproduce --envelope (test)" in md
    rows = list(csv.DictReader(paths["csv"].open()))
    assert {r["verdict"] for r in rows} == {"tracked", "lost"}
    data = json.loads(paths["json"].read_text())
    assert len(data["cells"]) == 2 and data["tracked_m"] == envelope.TRACKED_M
    assert paths["png"].read_bytes()[:8] == PNG


def test_ratio_needs_both_models(records):
    ltv = dict(records[0])
    nmpc = {**ltv, "model": "nmpc", "rms_xy": ltv["rms_xy"] / 2}
    assert envelope.ratios([ltv, nmpc]) == {("nominal", 1.0): pytest.approx(2.0)}
    assert "2.00 **over**" in envelope.table_markdown([ltv, nmpc], "x")


def test_unknown_model_on_the_command_line_is_exit_2(tmp_path, capsys):
    assert main(["--envelope", "--envelope-models", "ltv,bogus", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mpc.model" in err[0] and "bogus" in err[0]
