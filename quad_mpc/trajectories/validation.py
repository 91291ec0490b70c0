"""Validation of trajectory parameters: each raises ConfigError saying what is wrong."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quad_sim.errors import ConfigError


def real(name: str, value: Any, *, positive: bool = False, nonneg: bool = False,
         allow_inf: bool = False) -> float:
    """Validate one real number; ``allow_inf`` admits +inf only.

    Parameters
    ----------
    name : str
        What the value is, for the error message.
    value : Any
        The value to check (a bool is refused although Python calls it a number).
    positive, nonneg : bool
        Require > 0 or >= 0.
    allow_inf : bool
        Accept +inf (e.g. an unbounded duration).

    Returns
    -------
    float
    """
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got a bool ({value!r})")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        allowed = "finite or +inf" if allow_inf else "finite"
        raise ConfigError(f"{name} must be {allowed}, got {value!r}")
    if positive and not v > 0.0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")
    if nonneg and not v >= 0.0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")
    return v


def nonneg_real(name: str, value: Any) -> float:
    """:func:`real` that must also be >= 0."""
    return real(name, value, nonneg=True)


def vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    """Validate a sequence of ``length`` finite numbers; returns them as a tuple of floats."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ConfigError(f"{name} must be a sequence of {length} numbers, got {value!r}")
    if len(value) != length:
        raise ConfigError(f"{name} must have {length} elements, got {len(value)} ({value!r})")
    return tuple(real(f"{name}[{i}]", v) for i, v in enumerate(value))


def positive_duration(name: str, value: Any) -> float:
    """A duration > 0 [s]; None or +inf mean 'unbounded' (returned as math.inf)."""
    if value is None:
        return math.inf
    return real(name, value, positive=True, allow_inf=True)


def times_array(times: Any) -> np.ndarray:
    """Validate a 1-D array of finite sample times [s]; returns it as float, shape (n,)."""
    try:
        t = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"times must be a 1-D array of numbers, got {times!r}") from None
    if t.ndim != 1:
        raise ConfigError(f"times must be 1-D (n,), got shape {t.shape}")
    if not np.isfinite(t).all():
        raise ConfigError("times must be finite (found NaN or inf)")
    return t


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` itself, marked read-only (samples are shared, never edited in place)."""
    a.setflags(write=False)
    return a


def jsonable(value: Any) -> Any:
    """Tuples -> lists (recursively) and +inf -> None, so specs are YAML/JSON friendly."""
    if isinstance(value, (tuple, list)):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and math.isinf(value):
        return None
    return value


def unknown_keys(kind: str, params: Any, allowed: list[str]) -> None:
    """Refuse spec keys of trajectory type ``kind`` that are not in ``allowed``."""
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} for trajectory type {kind!r}; "
                          f"allowed: {allowed + ['type']}")
