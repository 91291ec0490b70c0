"""The error the MPC raises when its QP solver cannot be used."""

from quad_sim.errors import QuadError


class SolverError(QuadError, RuntimeError):
    """The QP solver could not be set up or returned something unusable."""


__all__ = ["SolverError"]
