"""Sensor schema: which states are measured, and their noise."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from quad_sim.config.base import Integer, Real, Schema, quantity
from quad_sim.state import NX

StateIndex = Annotated[Integer, Field(ge=0, le=NX - 1)]
NonNegativeReal = Annotated[Real, Field(ge=0.0)]


class SensorOutputs(Schema):
    """What is measured, and how noisily (the scenario's ``sensor:`` section)."""

    indices: tuple[StateIndex, ...] = quantity(
        (0, 1, 2, 6, 7, 8), "measured state indices (0..11: x y z vx vy vz phi theta psi p q "
        "r), distinct", "index", min_length=1)
    noise_std: tuple[NonNegativeReal, ...] | NonNegativeReal | None = quantity(
        None, "noise standard deviation per measured index (one value = all; null or 0 = "
        "noise-free)", "SI of the state")

    @model_validator(mode="after")
    def _sizes(self) -> "SensorOutputs":
        if len(set(self.indices)) != len(self.indices):
            raise ValueError(f"indices must be distinct, got {list(self.indices)}")
        std = self.noise_std
        if isinstance(std, tuple) and len(std) != len(self.indices):
            raise ValueError(f"noise_std must be one number or {len(self.indices)} numbers "
                             f"(one per measured index), got {len(std)}")
        return self

    def std_vector(self) -> tuple[float, ...]:
        """noise_std broadcast to one value per measured index."""
        std = 0.0 if self.noise_std is None else self.noise_std
        return tuple(std) if isinstance(std, tuple) else (float(std),) * len(self.indices)


class SensorSchema(SensorOutputs):
    """Measured state indices, noise, seed and noise keying (quad_sim.sensor.SensorConfig)."""

    seed: Integer = quantity(0, "noise seed", "1", ge=0, le=2 ** 63 - 1)
    period: Annotated[Real, Field(gt=0.0)] | None = quantity(
        None, "sample period the noise is keyed on (null: keyed on the call count)", "s")


__all__ = ["SensorOutputs", "SensorSchema"]
