"""The bag package's error: a bag that cannot be read or lacks what an analysis needs."""

from __future__ import annotations

from quad_sim.errors import QuadError

__all__ = ["BagError"]


class BagError(QuadError, IOError):
    """A bag is missing, not MCAP, corrupted, or lacks the topics an analysis needs."""
