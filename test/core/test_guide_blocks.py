"""The guides' short shell blocks, run as written: each in a fresh directory, in a shell, exit
status 0 and the output the guide promises."""

from __future__ import annotations

import subprocess

from doc_blocks import doc_block, runnable


def run_block(body: str, workdir) -> str:
    script = runnable(body, workdir)
    run = subprocess.run(["bash", "-e", "-c", script], cwd=workdir, capture_output=True,
                         text=True, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    return out


def test_getting_started_commands_answer_help(tmp_path):
    out = run_block(doc_block("getting-started"), tmp_path)
    for command in ("reproduce", "analyze", "replay"):
        assert f"usage: {command}" in out, out
    assert "Traceback" not in out, out


def test_campaign_list_validates_a_shipped_file(tmp_path):
    out = run_block(doc_block("campaign-list"), tmp_path)
    assert "usage: campaign" in out, out
    assert "60 runs" in out, out       # the guide's figure
    assert "g00-s0" in out, out
