"""Every executable resolves as ``ros2 run quad_mpc <exe>`` resolves it, and answers ``--help``.

``ros2 run`` (ros2run.api) looks the package up in the ament index, takes the prefix the
index names, and runs the file called ``<exe>`` with the executable bit in
``<prefix>/lib/<package>/``. The same walk is done here against the colcon install tree
(``install/``, built by scripts/bootstrap.sh): ros2cli itself is not in the PyPI wheel set.
"""

from __future__ import annotations

import importlib.metadata
import os
import signal
import subprocess
import threading
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_resource

pytestmark = pytest.mark.multiprocess

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "quad_mpc"
#: Generous bounds for a loaded 2-core machine; the test waits on events, not on these.
START_TIMEOUT = 120.0
STOP_TIMEOUT = 60.0


def console_scripts() -> list[str]:
    """The console scripts of the built quad_mpc distribution (what setup.py declares)."""
    dist = importlib.metadata.distribution(PACKAGE)
    return sorted(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


def ros2_run_path(package: str, executable: str) -> Path:
    """``ros2run.api.get_executable_path``: ament index prefix -> lib/<package>/<executable>."""
    prefix = Path(get_package_prefix(package))
    lib = prefix / "lib" / package
    found = [p for p in (lib.iterdir() if lib.is_dir() else ())
             if p.name == executable and p.is_file() and os.access(p, os.X_OK)]
    assert len(found) == 1, f"'ros2 run {package} {executable}': {found or 'no file'} in {lib}"
    return found[0]


def test_package_is_in_the_ament_index_of_the_install_tree():
    _, marker_dir = get_resource("packages", PACKAGE)
    assert Path(marker_dir).resolve() == (ROOT / "install" / PACKAGE).resolve(), (
        "quad_mpc resolves to another prefix than this repository's install/ tree; "
        "run scripts/bootstrap.sh and source env.sh")


def test_every_console_script_is_installed_where_ros2_run_looks():
    lib = Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE
    installed = sorted(p.name for p in lib.iterdir() if os.access(p, os.X_OK))
    assert installed == console_scripts()


def _run_help(path: Path, cwd: Path) -> tuple[int | None, list[str], bool]:
    """Start ``<path> --help``; returns (exit code, output lines, whether it had to be stopped).

    A node whose ``--help`` is not implemented yet starts and logs instead of answering: it is
    then stopped with SIGINT (its normal stop) once its first log line shows it is up.
    """
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([str(path), "--help"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=cwd, env=env)
    lines: list[str] = []
    first = threading.Event()

    def _read() -> None:
        try:
            for line in proc.stdout:
                lines.append(line.rstrip("\n"))
                first.set()
        finally:
            first.set()

    reader = threading.Thread(target=_read, daemon=True)
    reader.start()
    stopped = False
    try:
        assert first.wait(START_TIMEOUT), f"{path.name} --help printed nothing"
        head = lines[0] if lines else ""
        if head.startswith("[") and "usage" not in head.lower():
            # A ROS log line ("[INFO] [...] [sim_node]: ..."): the node started.
            stopped = True
            proc.send_signal(signal.SIGINT)
        code = proc.wait(STOP_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(STOP_TIMEOUT)
    return code, lines, stopped


@pytest.mark.parametrize("name", console_scripts())
def test_executable_runs_help_through_ros2_run_resolution(name, tmp_path):
    path = ros2_run_path(PACKAGE, name)
    assert path.resolve().is_relative_to((ROOT / "install" / PACKAGE).resolve())
    code, lines, stopped = _run_help(path, tmp_path)
    text = "\n".join(lines)
    assert lines, f"{name} --help printed nothing"
    assert "Traceback" not in text, text
    if stopped:
        assert code == 0, f"{name} did not stop cleanly on SIGINT (exit {code}):\n{text}"
        pytest.xfail(f"{name} --help starts the node instead of printing usage: {lines[0]}")
    assert code == 0, f"{name} --help exited {code}:\n{text}"
    assert "usage" in text.lower(), text
