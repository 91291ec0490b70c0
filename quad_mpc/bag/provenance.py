"""Where a recording comes from: the quad_mpc package version and the git revision."""

from __future__ import annotations

import subprocess
from pathlib import Path

__all__ = ["git_revision", "package_version"]


def package_version() -> str:
    """Version of quad_mpc: ``quad_mpc.__version__``, else the installed distribution's,
    else ``"dev"`` (a source checkout without metadata)."""
    try:
        import quad_mpc

        version = getattr(quad_mpc, "__version__", None)
        if version:
            return str(version)
    except ImportError:  # pragma: no cover - we are inside quad_mpc
        pass
    try:
        from importlib.metadata import version as dist_version

        return dist_version("quad_mpc")
    except Exception:  # noqa: BLE001 - not installed as a distribution: a source checkout
        return "dev"


def git_revision() -> str:
    """``git rev-parse HEAD`` of the source tree this package runs from, else ``"unknown"``."""
    package_dir = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "rev-parse", "--show-toplevel", "HEAD"],
                             cwd=package_dir, capture_output=True, text=True, timeout=5.0)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    lines = out.stdout.split()
    if out.returncode != 0 or len(lines) != 2 or len(lines[1]) != 40:
        return "unknown"
    # Only if that repository is ours (not, say, an unrelated repo around a venv).
    if not (Path(lines[0]) / "quad_mpc" / "__init__.py").resolve().parent == package_dir:
        return "unknown"
    return lines[1]
