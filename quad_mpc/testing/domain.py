"""ROS domains reserved for one test (or one session) on this machine.

A reservation is an exclusive ``flock`` on ``<tmp>/quad_mpc-ros-domains/<id>.lock``, held as
long as the :class:`DomainReservation` is open. Every process of the machine that reserves a
domain this way (pytest-xdist workers, several pytest sessions, campaigns) gets a different
one; the kernel drops a lock when its process ends, so a crashed test leaves nothing reserved.
Written here rather than taken from a library because the reservation must outlive nothing but
its holder, which a lock file held open gives exactly.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

from quad_sim.errors import QuadError

#: Domain IDs handed out: 0 (every ROS user's default) is left alone; Fast DDS derives its
#: UDP ports from the ID and allows at most 232 on Linux.
FIRST_DOMAIN, LAST_DOMAIN = 1, 232
#: Where the lock files live (one directory per machine, shared by every user's sessions).
LOCK_DIR_ENV = "QUAD_MPC_DOMAIN_LOCKS"


class DomainsExhausted(QuadError, RuntimeError):
    """Every ROS domain of :data:`FIRST_DOMAIN`..:data:`LAST_DOMAIN` is reserved."""


def lock_dir() -> Path:
    """The directory of the reservation lock files (``$QUAD_MPC_DOMAIN_LOCKS`` or
    ``<tmp>/quad_mpc-ros-domains``)."""
    path = Path(os.environ.get(LOCK_DIR_ENV) or
                Path(tempfile.gettempdir()) / "quad_mpc-ros-domains")
    path.mkdir(parents=True, exist_ok=True)
    return path


class DomainReservation:
    """One reserved ROS domain; :meth:`release` (or leaving the ``with`` block) frees it.

    Attributes
    ----------
    domain_id : int
        The reserved ROS_DOMAIN_ID, in [:data:`FIRST_DOMAIN`, :data:`LAST_DOMAIN`].

    Examples
    --------
    >>> from quad_mpc.testing import reserve_domain
    >>> with reserve_domain() as a, reserve_domain() as b:
    ...     a.domain_id != b.domain_id
    True
    """

    def __init__(self, domain_id: int, fd: int) -> None:
        self.domain_id = domain_id
        self._fd: int | None = fd

    def release(self) -> None:
        """Free the domain (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)          # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> "DomainReservation":
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"DomainReservation(domain_id={self.domain_id})"


def reserve_domain() -> DomainReservation:
    """Reserve a ROS domain no other reservation on this machine holds.

    The domains are tried in a random order, so that sessions which do not reserve (a plain
    random ``ROS_DOMAIN_ID``) are unlikely to collide with the reserved ones either.

    Returns
    -------
    DomainReservation

    Raises
    ------
    DomainsExhausted
        All 232 domains are held.
    """
    root = lock_dir()
    ids = list(range(FIRST_DOMAIN, LAST_DOMAIN + 1))
    random.SystemRandom().shuffle(ids)
    for domain_id in ids:
        fd = os.open(root / f"{domain_id}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainReservation(domain_id, fd)
    raise DomainsExhausted(f"all ROS domains {FIRST_DOMAIN}..{LAST_DOMAIN} are reserved "
                           f"(lock files in {root}); end some test sessions")
