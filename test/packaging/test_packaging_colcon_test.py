"""``colcon test --packages-select quad_mpc`` runs the package's pytest suite.

colcon's ament_python test task runs pytest only when setup.py declares pytest as a test
dependency (the ``test`` extra); without it colcon falls back to ``setup.py test``, which finds
no test and still reports success. Here colcon tests the package of this repository's build
(``build/``, ``install/``) on one fast test file and the JUnit result it writes is read back.
"""

from __future__ import annotations

import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SUBSET = "test/packaging/test_packaging_rosdep_keys.py"

# colcon test passes its pytest options (the JUnit prefix among them) through PYTEST_ADDOPTS.
pytestmark = pytest.mark.skipif(
    "--junit-prefix=quad_mpc" in os.environ.get("PYTEST_ADDOPTS", ""),
    reason="already running under colcon test (would start colcon test again)")


def test_colcon_test_runs_the_package_tests_with_pytest(tmp_path):
    results = tmp_path / "results"
    cmd = ["colcon", "--log-base", str(tmp_path / "log"), "test",
           "--base-paths", str(ROOT), str(ROOT / "quad_msgs"), str(ROOT / "tf2_msgs"),
           "--packages-select", "quad_mpc",
           "--build-base", str(ROOT / "build"), "--install-base", str(ROOT / "install"),
           "--test-result-base", str(results), "--event-handlers", "console_direct+",
           "--pytest-args", SUBSET]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    junit = results / "quad_mpc" / "pytest.xml"
    assert junit.is_file(), f"colcon test wrote no pytest result:\n{run.stdout}"
    root = ET.parse(junit).getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    assert int(suite.get("errors")) == 0 and int(suite.get("failures")) == 0, run.stdout
    cases = suite.findall("testcase")
    assert len(cases) == int(suite.get("tests")) > 1
    assert all(c.get("classname").startswith("quad_mpc.") for c in cases)
    assert any("test_packaging_rosdep_keys" in c.get("classname") for c in cases)

    summary = subprocess.run(["colcon", "test-result", "--test-result-base", str(results)],
                             capture_output=True, text=True, timeout=120)
    assert summary.returncode == 0, summary.stdout + summary.stderr
    assert f"{len(cases)} tests, 0 errors, 0 failures" in summary.stdout
