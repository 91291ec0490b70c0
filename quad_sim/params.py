"""Vehicle parameters: a frozen dataclass (SI units), the plant's runtime object.

Its fields, defaults, units, ranges and validation are those of the configuration schema
(:class:`quad_sim.config.vehicle.VehicleSchema`): the defaults are Table 1 of Islam, Okasha
and Idres, with the paper's motor limit ``omega_max = 848 rad/s`` (section 4).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_sim.config.base import adopt, build, defaults, validate
from quad_sim.config.vehicle import MismatchSchema, VehicleSchema


_DEFAULTS = defaults(VehicleSchema)


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of a '+' quadcopter (paper Table 1 by default).

    Attributes
    ----------
    mass : float
        Vehicle mass m [kg].
    gravity : float
        Gravitational acceleration g [m/s^2], acting along +z (down) in NED.
    arm_length : float
        Distance l from the centre of mass to each rotor axis [m].
    inertia : tuple of 3 float
        Principal moments of inertia (Ix, Iy, Iz) about the body FRD axes [kg m^2].
    rotor_inertia : float
        Inertia Ir of one rotor (motor + propeller) about its spin axis [kg m^2].
    kf : float
        Thrust coefficient: rotor thrust T_i = kf * Omega_i^2 [N s^2].
    km : float
        Drag-moment coefficient: rotor reaction moment kM * Omega_i^2 [N m s^2].
    kt : tuple of 3 float
        Translational drag coefficients along world x, y, z [N s/m].
    kr : tuple of 3 float
        Rotational drag coefficients about body x, y, z [N m s].
    omega_max : float
        Maximum rotor speed [rad/s]; every rotor saturates in [0, omega_max].
    motor_time_constant : float
        First-order motor lag on Omega_i^2 [s]; 0 disables it (the paper's configuration).
    """

    mass: float = _DEFAULTS["mass"]
    gravity: float = _DEFAULTS["gravity"]
    arm_length: float = _DEFAULTS["arm_length"]
    inertia: tuple[float, float, float] = _DEFAULTS["inertia"]
    rotor_inertia: float = _DEFAULTS["rotor_inertia"]
    kf: float = _DEFAULTS["kf"]
    km: float = _DEFAULTS["km"]
    kt: tuple[float, float, float] = _DEFAULTS["kt"]
    kr: tuple[float, float, float] = _DEFAULTS["kr"]
    omega_max: float = _DEFAULTS["omega_max"]
    motor_time_constant: float = _DEFAULTS["motor_time_constant"]

    def __post_init__(self) -> None:
        # Normalised to plain floats / tuples so the object is hashable and exact.
        adopt(self, VehicleSchema, "vehicle")

    # ------------------------------------------------------------------ derived values
    @property
    def hover_thrust(self) -> float:
        """Total thrust that balances gravity, m g [N]."""
        return self.mass * self.gravity

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds on u implied by 0 <= Omega_i <= omega_max.

        Returns
        -------
        lower, upper : ndarray, shape (4,)
            u1 in [0, 4 kf W], u2, u3 in [-kf W, kf W], u4 in [-2 kM W, 2 kM W] with
            W = omega_max^2 (N, N, N, N m). For the paper's vehicle: 90.0, 22.5, 22.5, 1.08.
        """
        w = self.omega_max ** 2
        upper = np.array([4.0 * self.kf * w, self.kf * w, self.kf * w, 2.0 * self.km * w])
        lower = np.array([0.0, -upper[1], -upper[2], -upper[3]])
        return lower, upper

    # ------------------------------------------------------------------ construction
    def replace(self, **changes: Any) -> "VehicleParams":
        """Return a copy with some fields changed (validated again)."""
        return build(VehicleParams, validate(VehicleSchema, {**self.to_dict(), **changes},
                                             "vehicle"))

    def scaled(self, mass: float = 1.0, inertia: float = 1.0, kf: float = 1.0,
               km: float = 1.0, drag: float = 1.0) -> "VehicleParams":
        """Model uncertainty: a copy with parameters multiplied by the given factors.

        Parameters
        ----------
        mass, inertia, kf, km, drag : float
            Positive scale factors (1.0 = nominal). ``drag`` scales both kt and kr.
        """
        validate(MismatchSchema, dict(mass=mass, inertia=inertia, kf=kf, km=km, drag=drag),
                 "scale factor")
        return self.replace(
            mass=self.mass * mass,
            inertia=tuple(i * inertia for i in self.inertia),
            kf=self.kf * kf,
            km=self.km * km,
            kt=tuple(k * drag for k in self.kt),
            kr=tuple(k * drag for k in self.kr),
        )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "VehicleParams":
        """Build from a dict (e.g. a YAML ``vehicle:`` section); unknown keys are an error."""
        return build(cls, validate(VehicleSchema, data, "vehicle"))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists for the triples), suitable for YAML/JSON."""
        out = dataclasses.asdict(self)
        for k, v in out.items():
            if isinstance(v, tuple):
                out[k] = list(v)
        return out


PAPER_VEHICLE = VehicleParams()
"""The paper's vehicle (Table 1, omega_max = 848 rad/s)."""

__all__ = ["VehicleParams", "PAPER_VEHICLE"]
