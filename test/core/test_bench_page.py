"""bench/bench_all.py writes the figures it printed into docs/performance.md's generated
section: the last measured figures only, with the machine and the load."""

from __future__ import annotations

import importlib.util
import io
import os
import platform
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench_all():
    spec = importlib.util.spec_from_file_location("bench_all", ROOT / "bench" / "bench_all.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def page(tmp_path: Path, bench_all, middle: str = "old figures: 1.0x (load 9.9)") -> Path:
    path = tmp_path / "performance.md"
    path.write_text(f"# Performance\n\nintro\n\n{bench_all.START}\n{middle}\n{bench_all.END}\n"
                    "\n## After\n\nkept\n")
    return path


def test_the_figures_replace_the_section_and_nothing_else(tmp_path, bench_all):
    path = page(tmp_path, bench_all)
    output = "=== in-process\n  daqp  compiled  110.0x met\n\ndone, load average 1.5\n"
    section = bench_all.figures_section(output, "x86_64, Test CPU, 2 cores",
                                        "2026-01-01 12:00 UTC", "load average 1.2",
                                        "load average 1.5")
    bench_all.write_figures(path, section)
    text = path.read_text()
    assert "old figures" not in text
    assert text.startswith("# Performance\n\nintro\n\n")
    assert text.endswith("\n## After\n\nkept\n")
    assert "110.0x met" in text
    assert ("2026-01-01 12:00 UTC, on x86_64, Test CPU, 2 cores; load average 1.2 at the start, "
            "load average 1.5 at the end") in text
    # a second run replaces the first: the page holds the last figures only
    bench_all.write_figures(path, section.replace("110.0x", "99.0x"))
    again = path.read_text()
    assert "110.0x" not in again and again.count("99.0x met") == 1
    assert again.count(bench_all.START) == 1 and again.count(bench_all.END) == 1


def test_the_printed_lines_go_in_a_text_block_and_are_kept_by_the_tee(bench_all):
    section = bench_all.figures_section("a | b\n", "m", "t", "l1", "l2")
    assert "\n```text\na | b\n```\n" in section and section.endswith(bench_all.END)
    shown = io.StringIO()
    tee = bench_all._Tee(shown)
    print("figure 1.0x", file=tee)
    assert shown.getvalue() == tee.kept.getvalue() == "figure 1.0x\n"


@pytest.mark.parametrize("middle", [None, "twice"])
def test_a_page_without_its_markers_is_left_alone(tmp_path, bench_all, middle):
    path = tmp_path / "performance.md"
    body = "# Performance\n\nno markers\n" if middle is None else (
        f"{bench_all.START}\n{bench_all.START}\n{bench_all.END}\n")
    path.write_text(body)
    with pytest.raises(ValueError, match="bench:start"):
        bench_all.write_figures(path, "new")
    assert path.read_text() == body


def test_the_machine_names_architecture_cpu_and_cores(bench_all):
    line = bench_all.machine()
    assert line.startswith(platform.machine() + ", ")
    assert line.endswith(f" {os.cpu_count()} cores")
    uname = subprocess.run(["uname", "-m"], capture_output=True, text=True).stdout.strip()
    assert uname in line


def test_the_performance_page_has_its_generated_section(bench_all):
    text = bench_all.PAGE.read_text()
    assert text.count(bench_all.START) == 1 and text.count(bench_all.END) == 1
    assert text.index(bench_all.START) < text.index(bench_all.END)
