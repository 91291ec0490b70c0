"""Vehicle parameters: frozen, validated dataclasses (SI units).

The defaults are Table 1 of Islam, Okasha and Idres, with the paper's motor limit
``omega_max = 848 rad/s`` (section 4).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_sim.errors import ConfigError


def _check_positive(name: str, value: Any, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def _check_triple(name: str, value: Any, allow_zero: bool = False) -> tuple[float, float, float]:
    try:
        seq = tuple(value)
    except TypeError:
        raise ConfigError(f"{name} must be a sequence of 3 numbers, got {value!r}") from None
    if len(seq) != 3:
        raise ConfigError(f"{name} must have 3 elements (x, y, z), got {len(seq)}")
    return tuple(_check_positive(f"{name}[{i}]", v, allow_zero) for i, v in enumerate(seq))


def dataclass_from_mapping(cls: type, data: Mapping[str, Any] | None, what: str,
                           item: str) -> Any:
    """Build the dataclass ``cls`` from a mapping (e.g. a YAML section), strictly.

    ``None`` gives the defaults; a non-mapping or unknown keys raise :class:`ConfigError`
    naming ``what`` (e.g. "mpc config") and listing the allowed keys; the values themselves are
    validated by ``cls.__post_init__``.
    """
    if data is None:
        return cls()
    if not isinstance(data, Mapping):
        raise ConfigError(f"{what} must be a mapping, got {type(data).__name__}")
    allowed = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown {item}(s) {unknown}; allowed: {allowed}")
    return cls(**dict(data))


#: One-line description with unit of every VehicleParams field (ROS parameter docs).
VEHICLE_DOCS = {
    "mass": "vehicle mass m [kg]",
    "gravity": "gravitational acceleration g [m/s^2]",
    "arm_length": "arm length l [m]",
    "inertia": "principal inertia (Ix, Iy, Iz) [kg m^2]",
    "rotor_inertia": "rotor inertia Ir [kg m^2]",
    "kf": "thrust coefficient kf [N s^2]",
    "km": "drag-moment coefficient kM [N m s^2]",
    "kt": "translational drag (x, y, z) [N s/m]",
    "kr": "rotational drag (x, y, z) [N m s]",
    "omega_max": "rotor speed limit [rad/s]",
    "motor_time_constant": "first-order motor lag [s]; 0 = off (the paper)",
}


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

    mass: float = 0.65
    gravity: float = 9.81
    arm_length: float = 0.23
    inertia: tuple[float, float, float] = (7.5e-3, 7.5e-3, 1.3e-2)
    rotor_inertia: float = 6e-5
    kf: float = 3.13e-5
    km: float = 7.5e-7
    kt: tuple[float, float, float] = (0.1, 0.1, 0.1)
    kr: tuple[float, float, float] = (0.1, 0.1, 0.1)
    omega_max: float = 848.0
    motor_time_constant: float = 0.0

    def __post_init__(self) -> None:
        # Validate and normalise to plain floats / tuples so the object is hashable and exact.
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("mass", _check_positive("mass", self.mass))
        put("gravity", _check_positive("gravity", self.gravity, allow_zero=True))
        put("arm_length", _check_positive("arm_length", self.arm_length))
        put("inertia", _check_triple("inertia", self.inertia))
        put("rotor_inertia", _check_positive("rotor_inertia", self.rotor_inertia, True))
        put("kf", _check_positive("kf", self.kf))
        put("km", _check_positive("km", self.km))
        put("kt", _check_triple("kt", self.kt, allow_zero=True))
        put("kr", _check_triple("kr", self.kr, allow_zero=True))
        put("omega_max", _check_positive("omega_max", self.omega_max))
        put("motor_time_constant",
            _check_positive("motor_time_constant", self.motor_time_constant, True))
        # Individually finite values can still overflow what the model derives from them.
        derived = [self.mass * self.gravity, 4.0 * self.kf * self.omega_max ** 2
                   if self.omega_max < 1e150 else math.inf,
                   2.0 * self.km * self.omega_max ** 2 if self.omega_max < 1e150 else math.inf]
        if not all(math.isfinite(v) for v in derived):
            raise ConfigError("vehicle parameters overflow: m g, 4 kf omega_max^2 and "
                              "2 kM omega_max^2 must be finite; got mass="
                              f"{self.mass!r}, kf={self.kf!r}, km={self.km!r}, "
                              f"omega_max={self.omega_max!r}")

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
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(
                f"unknown vehicle parameter(s) {sorted(unknown)}; allowed: "
                f"{[f.name for f in dataclasses.fields(self)]}")
        return dataclasses.replace(self, **changes)

    def scaled(self, mass: float = 1.0, inertia: float = 1.0, kf: float = 1.0,
               km: float = 1.0, drag: float = 1.0) -> "VehicleParams":
        """Model uncertainty: a copy with parameters multiplied by the given factors.

        Parameters
        ----------
        mass, inertia, kf, km, drag : float
            Positive scale factors (1.0 = nominal). ``drag`` scales both kt and kr.
        """
        for name, s in (("mass", mass), ("inertia", inertia), ("kf", kf), ("km", km),
                        ("drag", drag)):
            _check_positive(f"scale factor {name}", s)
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
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError(f"vehicle parameters must be a mapping, got {type(data).__name__}")
        return cls().replace(**dict(data))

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
