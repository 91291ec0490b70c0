"""The project's exception hierarchy (shared by ``quad_sim`` and ``quad_mpc``).

The ROS-free core raises these; nodes catch them, log (throttled) and fall back safely.
Every message says what was wrong and what is allowed.
"""


class QuadError(Exception):
    """Base class of every error raised on purpose by this project."""


class ConfigError(QuadError, ValueError):
    """A parameter, scenario entry or array has a wrong value, type or shape."""


class ModelValidityError(QuadError, ArithmeticError):
    """The state left the region where the model is valid (non-finite, pitch at +-pi/2)."""
