"""Where a recording or a report comes from: git revision and dirty flag, package versions,
configuration hash, date and machine."""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["collect", "config_hash", "git_dirty", "git_revision", "package_version"]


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


#: Distributions whose versions decide the numbers (solver, numerics, figures, ROS client).
_VERSIONED = ("numpy", "scipy", "osqp", "daqp", "matplotlib", "pyyaml", "mcap", "rclpy")


def git_dirty() -> bool | None:
    """True if the source tree has uncommitted changes, None if it is not a git checkout."""
    if git_revision() == "unknown":
        return None
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                             cwd=Path(__file__).resolve().parents[1], capture_output=True,
                             text=True, timeout=10.0)
    except (OSError, subprocess.SubprocessError):
        return None
    return bool(out.stdout.strip()) if out.returncode == 0 else None


def config_hash(config: Any) -> str:
    """SHA-256 (first 16 hex digits) of ``config`` as canonical JSON (sorted keys)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def collect(config: Any = None) -> dict[str, Any]:
    """Everything needed to say where a result comes from.

    Parameters
    ----------
    config : JSON-able, optional
        The configuration the result was computed from (hashed with :func:`config_hash`).

    Returns
    -------
    dict
        ``git_revision``, ``git_dirty``, ``package_version``, ``packages`` (name -> version of
        the libraries that decide the numbers, absent ones left out), ``config_hash`` (None
        without a config), ``date`` (UTC, ISO 8601) and ``machine`` (host, architecture,
        processor count, Python version).
    """
    from importlib.metadata import PackageNotFoundError, version as dist_version

    packages = {}
    for name in _VERSIONED:
        try:
            packages[name] = dist_version(name)
        except PackageNotFoundError:
            continue
    return {
        "git_revision": git_revision(), "git_dirty": git_dirty(),
        "package_version": package_version(), "packages": packages,
        "config_hash": None if config is None else config_hash(config),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"host": platform.node(), "arch": platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version(),
                    "system": platform.platform(terse=True)},
    }
