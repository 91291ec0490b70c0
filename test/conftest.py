"""Test session setup: loopback-only DDS, a reserved ROS_DOMAIN_ID per session, repo on sys.path.

Every rclpy process a test starts (in-process or as a subprocess, which inherits this
environment) uses quad_mpc's loopback profile, so no test traffic leaves 127.0.0.1. The session's
domain is reserved machine-wide (quad_mpc.testing.reserve_domain, held until the session ends),
so parallel sessions and pytest-xdist workers never see each other; the tests that ask for the
plugin's ``ros_domain``, ``ros_graph`` or ``fly`` fixtures get a domain of their own besides.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from quad_mpc.ros.dds import configure_dds  # noqa: E402
from quad_mpc.testing import reserve_domain  # noqa: E402

configure_dds()
_SESSION_DOMAIN = reserve_domain()      # released when the session's process exits
os.environ["ROS_DOMAIN_ID"] = str(_SESSION_DOMAIN.domain_id)
os.environ.setdefault("MPLBACKEND", "Agg")

try:  # hypothesis: derandomized, bounded profile in CI (HYPOTHESIS_PROFILE=ci)
    from hypothesis import HealthCheck, settings

    settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("dev", deadline=None)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
except ImportError:  # pragma: no cover - hypothesis is in requirements.txt
    pass


def pytest_report_header(config):
    return (f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
            f"FASTDDS_DEFAULT_PROFILES_FILE={os.environ.get('FASTDDS_DEFAULT_PROFILES_FILE')}")
