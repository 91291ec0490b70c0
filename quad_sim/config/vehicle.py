"""Vehicle schema: the physical parameters (paper Table 1) and the plant's model mismatch."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from quad_sim.config.base import Real, Schema, quantity

PositiveReal = Annotated[Real, Field(gt=0.0)]
NonNegativeReal = Annotated[Real, Field(ge=0.0)]
Triple = tuple[PositiveReal, PositiveReal, PositiveReal]
NonNegativeTriple = tuple[NonNegativeReal, NonNegativeReal, NonNegativeReal]


class VehicleSchema(Schema):
    """Physical parameters of a '+' quadcopter; the defaults are the paper's (Table 1, with
    the motor limit omega_max = 848 rad/s of its section 4)."""

    mass: Real = quantity(0.65, "vehicle mass m", "kg", gt=0.0)
    gravity: Real = quantity(9.81, "gravitational acceleration g (along +z, down, in NED)",
                             "m/s^2", ge=0.0)
    arm_length: Real = quantity(0.23, "arm length l: centre of mass to each rotor axis", "m",
                                gt=0.0)
    inertia: Triple = quantity((7.5e-3, 7.5e-3, 1.3e-2),
                               "principal moments of inertia (Ix, Iy, Iz), body FRD", "kg m^2")
    rotor_inertia: Real = quantity(6e-5, "rotor inertia Ir about its spin axis", "kg m^2",
                                   ge=0.0)
    kf: Real = quantity(3.13e-5, "thrust coefficient kf: T_i = kf Omega_i^2", "N s^2", gt=0.0)
    km: Real = quantity(7.5e-7, "drag-moment coefficient kM: reaction moment kM Omega_i^2",
                        "N m s^2", gt=0.0)
    kt: NonNegativeTriple = quantity((0.1, 0.1, 0.1),
                                     "translational drag along world x, y, z", "N s/m")
    kr: NonNegativeTriple = quantity((0.1, 0.1, 0.1), "rotational drag about body x, y, z",
                                     "N m s")
    omega_max: Real = quantity(848.0, "rotor speed limit; rotors saturate in [0, omega_max]",
                               "rad/s", gt=0.0)
    motor_time_constant: Real = quantity(0.0, "first-order motor lag on Omega_i^2; 0 = off "
                                         "(the paper)", "s", ge=0.0)

    @model_validator(mode="after")
    def _derived_values_are_finite(self) -> "VehicleSchema":
        # Individually finite values can still overflow what the model derives from them.
        w = self.omega_max ** 2 if self.omega_max < 1e150 else math.inf
        if not all(math.isfinite(v) for v in (self.mass * self.gravity, 4.0 * self.kf * w,
                                               2.0 * self.km * w)):
            raise ValueError(
                "vehicle parameters overflow: m g, 4 kf omega_max^2 and 2 kM omega_max^2 must "
                f"be finite; got mass={self.mass!r}, kf={self.kf!r}, km={self.km!r}, "
                f"omega_max={self.omega_max!r}")
        return self


def _factor(name: str) -> Real:
    return quantity(1.0, f"true / nominal factor on {name} (1 = no mismatch)", "1", gt=0.0)


class MismatchSchema(Schema):
    """Model mismatch: the true vehicle is the nominal one with these factors applied."""

    mass: Real = _factor("the mass")
    inertia: Real = _factor("the inertia")
    kf: Real = _factor("kf")
    km: Real = _factor("kM")
    drag: Real = _factor("kt and kr (drag)")

    @property
    def any(self) -> bool:
        """True unless every factor is 1 (the controller's model is the true vehicle)."""
        return any(getattr(self, k) != 1.0 for k in type(self).model_fields)


__all__ = ["MismatchSchema", "VehicleSchema"]
