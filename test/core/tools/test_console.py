"""The tools' console: full lines when written to a file (progress and tables not cut)."""

from __future__ import annotations

import doctest
import subprocess
import sys

import quad_mpc.tools


def test_the_examples_run():
    assert doctest.testmod(quad_mpc.tools).failed == 0


def test_a_long_progress_line_written_to_a_file_is_not_cut(tmp_path):
    code = ("from quad_mpc.tools import console\n"
            "console().print('complex_helix_fast_nodisturbance' + ' x' * 60, markup=False)\n")
    with open(tmp_path / "log", "w") as log:
        subprocess.run([sys.executable, "-c", code], stderr=log, check=True)
    text = (tmp_path / "log").read_text()
    assert "complex_helix_fast_nodisturbance" in text and "..." not in text
    assert len(text.splitlines()) == 1
