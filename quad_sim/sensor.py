"""Measurement model: selected state components plus seeded Gaussian noise.

``y = x[indices] + noise``, shape ``(len(indices),)``. The default measures position and Euler
angles (indices 0, 1, 2, 6, 7, 8), as a motion-capture system would. Measured roll and yaw
(indices 6 and 8) are wrapped to (-pi, pi] after the noise is added, like the plant's state.

Noise is keyed on a sample index, so it is reproducible and independent of anything else drawn:
the j-th sample uses standard-normal vector ``z_j`` of a :class:`~quad_sim.disturbances.
GaussianStream` with entropy ``(seed, 2)``. The index j is

* ``round(t / period)`` when ``period`` [s] is given (measuring twice at the same sample time
  gives the same noise), or
* the number of ``measure`` calls since construction / :meth:`Sensor.reset` otherwise.

Scenario YAML schema (:meth:`SensorConfig.from_mapping` / :meth:`Sensor.from_mapping`)::

    sensor:
      indices: [0, 1, 2, 6, 7, 8]     # measured state indices (0..11, no repeats)
      noise_std: [0.01, 0.01, 0.01, 0.002, 0.002, 0.002]   # or one number; SI units (m, rad)
      seed: 0                          # int >= 0
      period: 0.25                     # optional [s]: key the noise on round(t / period)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from quad_sim.config.base import adopt, build, validate
from quad_sim.config.sensor import SensorSchema
from quad_sim.disturbances import GaussianStream
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.plant import as_float_list, wrap_angle
from quad_sim.state import NX, PHI, PSI

DEFAULT_INDICES = (0, 1, 2, 6, 7, 8)
_SENSOR_STREAM = 2   # domain tag in the noise entropy (0/1 are the plant's disturbances)


@dataclass(frozen=True)
class SensorConfig:
    """Validated sensor specification.

    Attributes
    ----------
    indices : tuple of int
        Measured state indices (0..11, distinct).
    noise_std : tuple of float
        Standard deviation per measured component (SI units of that component), >= 0.
        Given as None or one number, it is broadcast (None = noise-free).
    seed : int
        Noise seed (>= 0).
    period : float or None
        Sample period [s] the noise is keyed on, or None to key it on the call count.
    """

    indices: tuple[int, ...] = DEFAULT_INDICES
    noise_std: tuple[float, ...] | float | None = None
    seed: int = 0
    period: float | None = None

    def __post_init__(self) -> None:
        valid = adopt(self, SensorSchema, "sensor")
        object.__setattr__(self, "noise_std", valid.std_vector())

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "SensorConfig":
        """Build from a mapping (e.g. a YAML ``sensor:`` section); unknown keys are an error."""
        valid = validate(SensorSchema, data, "sensor")
        config = build(cls, valid)
        object.__setattr__(config, "noise_std", valid.std_vector())
        return config


class Sensor:
    """Measures ``x[indices]`` with seeded Gaussian noise.

    Parameters
    ----------
    indices : sequence of int
        Measured state indices (default position and Euler angles: 0, 1, 2, 6, 7, 8).
    noise_std : sequence of float or float, optional
        Std per measured component (m, m/s, rad or rad/s); None = noise-free.
    seed : int
        Noise seed (>= 0).
    period : float, optional
        Key the noise on ``round(t / period)`` instead of on the call count.
    """

    def __init__(self, indices: Sequence[int] = DEFAULT_INDICES,
                 noise_std: Sequence[float] | float | None = None, seed: int = 0, *,
                 period: float | None = None) -> None:
        self._config = SensorConfig(indices, noise_std, seed, period)
        self._std = np.array(self._config.noise_std)
        self._noisy = bool(np.any(self._std > 0.0))
        self._wrap = [j for j, i in enumerate(self._config.indices) if i in (PHI, PSI)]
        self.reset()

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "Sensor":
        """A sensor from a YAML ``sensor:`` mapping (see the module docstring)."""
        return cls.from_config(SensorConfig.from_mapping(data))

    @classmethod
    def from_config(cls, config: SensorConfig) -> "Sensor":
        """A sensor from a validated :class:`SensorConfig`."""
        return cls(config.indices, config.noise_std, config.seed, period=config.period)

    @property
    def config(self) -> SensorConfig:
        """The sensor's specification."""
        return self._config

    @property
    def indices(self) -> tuple[int, ...]:
        """Measured state indices."""
        return self._config.indices

    @property
    def noise_std(self) -> np.ndarray:
        """(len(indices),) noise standard deviations."""
        return self._std.copy()

    @property
    def size(self) -> int:
        """Number of measured components."""
        return len(self._config.indices)

    def reset(self) -> None:
        """Restart the noise sequence (call counter and generator cache)."""
        self._count = 0
        self._gauss = GaussianStream((self._config.seed, _SENSOR_STREAM), self.size)

    def measure(self, x: np.ndarray, t: float) -> np.ndarray:
        """Measurement of state x at time t [s].

        Parameters
        ----------
        x : array_like, shape (12,)
            True state.
        t : float
            Time [s] (used to key the noise when ``period`` is set).

        Returns
        -------
        ndarray, shape (len(indices),)

        Raises
        ------
        ConfigError
            x has the wrong shape, or t is not a finite number.
        ModelValidityError
            x is non-finite.
        """
        xs = as_float_list("state x", x, NX)
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ConfigError(f"t must be a number [s], got {t!r}") from None
        if not math.isfinite(t):
            raise ConfigError(f"t must be finite [s], got {t!r}")
        y = [xs[i] for i in self._config.indices]
        if not all(map(math.isfinite, y)):
            raise ModelValidityError(f"cannot measure a non-finite state: {xs}")
        if self._noisy:
            period = self._config.period
            j = self._count if period is None else round(t / period)
            z = self._gauss.sample(j)
            y = [yi + s * zi for yi, s, zi in zip(y, self._config.noise_std, z)]
        self._count += 1
        for j in self._wrap:
            y[j] = wrap_angle(y[j])
        return np.array(y)


__all__ = ["Sensor", "SensorConfig", "DEFAULT_INDICES"]
