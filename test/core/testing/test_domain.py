"""Machine-wide ROS domain reservations (quad_mpc.testing.domain): ROS-free."""

from __future__ import annotations

import subprocess
import sys

import pytest

from quad_mpc.testing import DomainsExhausted, reserve_domain
from quad_mpc.testing.domain import FIRST_DOMAIN, LAST_DOMAIN, LOCK_DIR_ENV


@pytest.fixture
def locks(tmp_path, monkeypatch):
    monkeypatch.setenv(LOCK_DIR_ENV, str(tmp_path))
    return tmp_path


def test_reservations_are_distinct_until_released(locks):
    held = [reserve_domain() for _ in range(20)]
    ids = [r.domain_id for r in held]
    assert len(set(ids)) == 20 and all(FIRST_DOMAIN <= i <= LAST_DOMAIN for i in ids)
    for r in held:
        r.release()
        r.release()                         # idempotent
    again = [reserve_domain() for _ in range(LAST_DOMAIN - FIRST_DOMAIN + 1)]
    assert sorted(r.domain_id for r in again) == list(range(FIRST_DOMAIN, LAST_DOMAIN + 1))
    with pytest.raises(DomainsExhausted, match="all ROS domains 1..232 are reserved"):
        reserve_domain()
    for r in again:
        r.release()


def test_another_process_never_gets_a_held_domain(locks):
    """What keeps pytest-xdist workers apart: a domain held here is skipped by another
    process (the flock is per open file, machine-wide); its exit frees its own."""
    with reserve_domain() as mine:
        code = ("from quad_mpc.testing import reserve_domain\n"
                "print(' '.join(str(reserve_domain().domain_id) for _ in range(231)))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout.split()
        assert len(out) == 231 and str(mine.domain_id) not in out
    with reserve_domain():                 # the child's 231 were freed when it exited
        pass


def test_the_ros_domain_fixture_holds_its_domain_and_sets_the_environment(ros_domain):
    import fcntl
    import os

    from quad_mpc.testing.domain import lock_dir

    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain)
    assert os.environ["FASTDDS_DEFAULT_PROFILES_FILE"].endswith("fastdds_loopback.xml")
    fd = os.open(lock_dir() / f"{ros_domain}.lock", os.O_RDWR)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


def test_the_docstring_examples_run(locks):
    import doctest

    import quad_mpc.testing.domain as module

    result = doctest.testmod(module)
    assert result.attempted >= 1 and result.failed == 0, result
