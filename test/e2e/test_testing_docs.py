"""docs/guides/testing.md's user test file, run as it stands in a directory outside the project
against the installed package (the plugin comes from its pytest11 entry point), beside a test
that fails on purpose: its report holds the node's log."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

DOC = Path(__file__).resolve().parents[2] / "docs" / "guides" / "testing.md"


def user_files() -> dict[str, str]:
    """The doc's python blocks that begin with ``# test_<name>.py``, by file name."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    return {m.group(1): b for b in blocks if (m := re.match(r"# (test_\w+\.py)", b))}


def test_the_documented_test_file_passes_outside_the_project(tmp_path):
    files = user_files()
    assert list(files) == ["test_quad_graph.py"]
    files["test_fails_on_purpose.py"] = textwrap.dedent("""
        def test_fails(ros_graph):
            proc = ros_graph.start("mpc_node", params={"mode": "realtime"})
            print("PID", proc.pid)
            assert False, "on purpose"
        """)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    repo = str(DOC.parents[2])
    # the installed package only: nothing of the source tree on the path, no conftest, no ini
    path = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
            if p and os.path.realpath(p) != os.path.realpath(repo)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-W", "ignore::DeprecationWarning", *files], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode == 1, out
    assert re.search(r"\b1 failed, 2 passed\b", out), out
    assert "FAILED test_fails_on_purpose.py::test_fails" in out, out
    # the failed test's report: the node's stderr, up to its stop (the node is gone)
    assert "quad_mpc: mpc_node stderr (exit code 0)" in out, out
    assert "mpc_node ready" in out.split("quad_mpc: mpc_node stderr")[1], out
    pid = int(out.split("PID ")[1].split()[0])
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
