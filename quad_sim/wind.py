"""Wind as moving air: a constant mean wind plus Dryden turbulence, seen through the drag.

The plant's translational drag acts on the airspeed, the vehicle's velocity relative to the air:
``F_drag = -kt * (v - w(t))`` (world NED, per axis, ``kt`` of the true vehicle). With the
model's linear drag this is ``-kt * v + kt * w(t)``, so a wind field enters every variant of the
equations of motion (the Python sub-steps, the compiled kernel, :class:`~quad_sim.batch.
BatchPlant`) as the external force ``kt * w(t)``; :func:`quad_sim.dynamics.state_derivative`
with its ``wind`` argument is the reference the tests hold them to. The rotational drag acts on
the body rates (a uniform wind has no rotation), so the wind adds no torque.

Turbulence: the Dryden model of MIL-F-8785C (section 3.7.2) / MIL-HDBK-1797, low-altitude rules
(altitude h from 10 ft to 1000 ft above ground, h in feet in the formulas):

========================  =====================================================
scale lengths [ft]        ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``
intensities               ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w /
                          (0.177 + 0.000823 h)^0.4``
W20 (wind at 20 ft)       light 15 kt, moderate 30 kt, severe 45 kt
longitudinal u            ``H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + L_u s / V)``
lateral v, vertical w     ``H(s) = sigma sqrt(L / (pi V)) (1 + sqrt(3) L s / V) /
                          (1 + L s / V)^2``
========================  =====================================================

driven by white noise of two-sided power spectral density pi: the specification's spectra
``Phi(omega) = |H(j omega)|^2`` are one-sided in omega [rad/s] (``int_0^inf Phi = sigma^2``),
so each component has the variance ``sigma^2``. ``u`` lies along the mean wind's horizontal direction (north when
there is none), ``v`` horizontal to its right, ``w`` down. ``V`` is the airspeed that turns the
spatial turbulence into a time signal (Taylor's frozen-turbulence hypothesis); it is a setting
(default: the mean wind speed), fixed over the run, so that the wind is a function of time and
the seeds only.

The filters are sampled exactly on a grid of ``period`` seconds (the discrete state transition
and the Van Loan process-noise covariance, scipy), started in their stationary distribution, so
the variances are the model's from t = 0; between grid points the gust is interpolated linearly
(continuous: RK4 integrates it smoothly). The white-noise samples come from the counter-based
:class:`~quad_sim.disturbances.GaussianStream`, so the wind at time t depends only on t and the
seeds, never on how the simulation was cut into calls.

Example
-------
>>> from quad_sim.wind import make_wind
>>> wind = make_wind({"mean": [3.0, 0.0, 0.0],
...                   "turbulence": {"intensity": "light", "altitude": 4.0, "seed": 1}})
>>> evaluate = wind.evaluator(plant_seed=0)
>>> w = evaluate(2.5)            # (3,) air velocity, world NED [m/s]
>>> len(w)
3
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Mapping

import numpy as np
import scipy.linalg
import scipy.signal

from quad_sim.disturbances import GaussianStream, _number, _seed, _vector
from quad_sim.errors import ConfigError

FT = 0.3048                      #: [m] per foot
KNOT = 0.514444                  #: [m/s] per knot
#: Wind speed at 20 ft [kt] of each turbulence intensity (MIL-F-8785C, low altitude).
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Altitude range [m] of the low-altitude rules (10 ft to 1000 ft).
ALTITUDE_RANGE = (10.0 * FT, 1000.0 * FT)
#: Smallest airspeed [m/s] the Dryden filters accept (their time constants grow as 1 / V).
MIN_AIRSPEED = 0.5
#: Largest mean wind [m/s] accepted (a safety bound far beyond what this vehicle can fly in).
MAX_WIND = 50.0
#: Seed-stream domain of the turbulence (0: input disturbances, 1: external wrenches).
WIND_DOMAIN = 2

WindEvaluator = Callable[[float], tuple[float, float, float]]


def low_altitude_parameters(altitude: float, intensity: str) -> dict[str, float]:
    """Dryden scale lengths [m] and intensities [m/s] by the MIL-F-8785C low-altitude rules.

    Parameters
    ----------
    altitude : float
        Height above ground [m], in ``ALTITUDE_RANGE`` (10 ft .. 1000 ft).
    intensity : {"light", "moderate", "severe"}

    Returns
    -------
    dict
        ``L_u, L_v, L_w`` [m] and ``sigma_u, sigma_v, sigma_w`` [m/s].
    """
    h = altitude / FT
    sigma_w = 0.1 * W20_KNOTS[intensity] * KNOT
    k = 0.177 + 0.000823 * h
    l_uv = h / k ** 1.2 * FT
    return {"L_u": l_uv, "L_v": l_uv, "L_w": h * FT,
            "sigma_u": sigma_w / k ** 0.4, "sigma_v": sigma_w / k ** 0.4, "sigma_w": sigma_w}


def dryden_filters(params: Mapping[str, float], airspeed: float
                   ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Continuous state-space (A, B, C) of the three Dryden shaping filters (u, v, w).

    ``B`` includes the factor sqrt(pi) of the spectra's convention (module docstring): driven
    by unit-intensity white noise, each output has the variance ``sigma^2``.
    """
    v = airspeed
    out = []
    for axis in "uvw":
        sigma, length = params[f"sigma_{axis}"], params[f"L_{axis}"]
        tau = length / v
        if axis == "u":
            num, den = [sigma * math.sqrt(2.0 * length / (math.pi * v))], [tau, 1.0]
        else:
            gain = sigma * math.sqrt(length / (math.pi * v))
            num, den = [gain * math.sqrt(3.0) * tau, gain], [tau * tau, 2.0 * tau, 1.0]
        a, b, c, _ = scipy.signal.tf2ss(num, den)
        out.append((a, b * math.sqrt(math.pi), c))
    return out


def discretize_noise(a: np.ndarray, b: np.ndarray, period: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Exact sampling of ``x' = A x + B xi`` (xi unit white noise): ``(Ad, Qd)`` with
    ``x[k+1] = Ad x[k] + w_k``, ``w_k ~ N(0, Qd)`` (Van Loan's method)."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n], m[:n, n:], m[n:, n:] = -a, b @ b.T, a.T
    e = scipy.linalg.expm(m * period)
    ad = e[n:, n:].T
    qd = ad @ e[:n, n:]
    return ad, 0.5 * (qd + qd.T)


@dataclass(frozen=True)
class DrydenTurbulence:
    """Dryden turbulence settings (see the module docstring).

    Attributes
    ----------
    intensity : {"light", "moderate", "severe"}
        Sets W20 (15, 30, 45 kt).
    altitude : float
        Height above ground [m] for the low-altitude rules, 3.048 .. 304.8 (10 .. 1000 ft).
    airspeed : float or None
        V [m/s] of the spatial-to-time conversion, >= 0.5; None: the mean wind speed.
    period : float
        Sample period [s] of the filters, in (0, 0.1]; the gust is linear in between.
    seed : int
        Seed (>= 0), mixed with the plant's seed.
    """

    intensity: str = "light"
    altitude: float = 4.0
    airspeed: float | None = None
    period: float = 0.01
    seed: int = 0

    def __post_init__(self) -> None:
        if self.intensity not in W20_KNOTS:
            raise ConfigError(f"wind.turbulence.intensity must be one of {list(W20_KNOTS)}, "
                              f"got {self.intensity!r}")
        lo, hi = ALTITUDE_RANGE
        alt = _number("wind.turbulence.altitude", self.altitude)
        if not lo <= alt <= hi:
            raise ConfigError(f"wind.turbulence.altitude must lie in [{lo:.4g}, {hi:.4g}] m "
                              f"(10-1000 ft, the low-altitude rules), got {self.altitude!r}")
        object.__setattr__(self, "altitude", alt)
        if self.airspeed is not None:
            object.__setattr__(self, "airspeed", _number(
                "wind.turbulence.airspeed", self.airspeed, minimum=MIN_AIRSPEED,
                maximum=MAX_WIND))
        object.__setattr__(self, "period", _number("wind.turbulence.period", self.period,
                                                   minimum=0.0, strict=True, maximum=0.1))
        object.__setattr__(self, "seed", _seed("wind.turbulence.seed", self.seed))

    def parameters(self) -> dict[str, float]:
        """Scale lengths [m] and intensities [m/s] (:func:`low_altitude_parameters`)."""
        return low_altitude_parameters(self.altitude, self.intensity)


@dataclass(frozen=True)
class WindField:
    """The air's velocity w(t) in world NED [m/s]: ``mean`` plus optional turbulence.

    Attributes
    ----------
    mean : tuple of 3 float
        Constant mean wind, world NED [m/s] (the velocity of the air: ``[3, 0, 0]`` blows
        towards north), each |component| <= 50.
    turbulence : DrydenTurbulence or None
    """

    KEYS: ClassVar[tuple[str, ...]] = ("mean", "turbulence")
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: DrydenTurbulence | None = None

    def __post_init__(self) -> None:
        mean = _vector("wind.mean", self.mean, 3)
        if max(abs(v) for v in mean) > MAX_WIND:
            raise ConfigError(f"wind.mean components must lie in [-{MAX_WIND:g}, "
                              f"{MAX_WIND:g}] m/s, got {list(mean)}")
        object.__setattr__(self, "mean", mean)
        turb = self.turbulence
        if isinstance(turb, Mapping):
            turb = _build(DrydenTurbulence, turb, "wind.turbulence")
        elif turb is not None and not isinstance(turb, DrydenTurbulence):
            raise ConfigError(f"wind.turbulence must be a mapping or null, got {turb!r}")
        if turb is not None and turb.airspeed is None and math.hypot(*mean) < MIN_AIRSPEED:
            raise ConfigError(
                f"wind.turbulence needs an airspeed >= {MIN_AIRSPEED} m/s: the mean wind is "
                f"{math.hypot(*mean):.3g} m/s; set wind.turbulence.airspeed")
        object.__setattr__(self, "turbulence", turb)

    @property
    def steady(self) -> bool:
        """True without turbulence: the wind is the constant ``mean``."""
        return self.turbulence is None

    @property
    def airspeed(self) -> float:
        """V [m/s] of the turbulence filters (the setting, else the mean wind speed)."""
        t = self.turbulence
        return float(t.airspeed) if t is not None and t.airspeed is not None \
            else math.hypot(*self.mean)

    def axes(self) -> np.ndarray:
        """(3, 3) columns: the turbulence axes u, v, w in world NED."""
        heading = math.atan2(self.mean[1], self.mean[0]) if math.hypot(*self.mean[:2]) > 0 \
            else 0.0
        c, s = math.cos(heading), math.sin(heading)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def evaluator(self, plant_seed: int = 0, stream: tuple[int, ...] = (WIND_DOMAIN, 0)
                  ) -> WindEvaluator:
        """``w(t)``: the air velocity (3,) world NED [m/s] at time t [s] (t < 0: as t = 0)."""
        mean = self.mean
        if self.turbulence is None:
            return lambda t: mean
        gusts = _Gusts(self, (int(plant_seed), self.turbulence.seed) + tuple(stream))
        return gusts

    def at(self, t: float, plant_seed: int = 0) -> np.ndarray:
        """The air velocity (3,) at time ``t`` [s] (a fresh evaluator each call: tests)."""
        return np.array(self.evaluator(plant_seed)(t))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping that :func:`make_wind` accepts."""
        return {"mean": list(self.mean), "turbulence": None if self.turbulence is None
                else dataclasses.asdict(self.turbulence)}


class _Gusts:
    """The sampled Dryden process of one wind field (a callable ``w(t)``, see WindField).

    States are kept at checkpoints every ``BLOCK`` samples, and the outputs of the last block
    used, so that any time can be evaluated without storing the whole run.
    """

    BLOCK = 1024

    def __init__(self, wind: WindField, entropy: tuple[int, ...]) -> None:
        turb = wind.turbulence
        assert turb is not None
        filters = dryden_filters(turb.parameters(), wind.airspeed)
        blocks = [discretize_noise(a, b, turb.period) for a, b, _ in filters]
        self._ad = scipy.linalg.block_diag(*(ad for ad, _ in blocks))
        self._lq = scipy.linalg.block_diag(*(_chol(qd) for _, qd in blocks))
        c = scipy.linalg.block_diag(*(c for _, _, c in filters))       # (3, n)
        self._c = wind.axes() @ c                                        # world NED
        stationary = scipy.linalg.solve_discrete_lyapunov(
            self._ad, self._lq @ self._lq.T)
        self._n = self._ad.shape[0]
        self._entropy = entropy
        self._mean = wind.mean
        self._period = turb.period
        start = GaussianStream(entropy + (1,), self._n).sample(0)
        self._checkpoints = [_chol(stationary) @ np.array(start)]
        self._block_index = -1
        self._block: list[tuple[float, float, float]] = []

    def _load(self, b: int) -> None:
        while len(self._checkpoints) <= b:
            self._run(len(self._checkpoints) - 1)
        self._run(b)

    def _run(self, b: int) -> None:
        """Outputs of samples b*BLOCK .. (b+1)*BLOCK; stores the next checkpoint."""
        # The block's white noise in one draw, keyed on (entropy, b) only.
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            self._entropy + (b,))))
        noise = rng.standard_normal((self.BLOCK, self._n)) @ self._lq.T
        states = np.empty((self.BLOCK + 1, self._n))
        x = states[0] = self._checkpoints[b]
        ad = self._ad
        for i in range(self.BLOCK):
            x = states[i + 1] = ad @ x + noise[i]
        if len(self._checkpoints) == b + 1:
            self._checkpoints.append(x.copy())
        out = states @ self._c.T + np.asarray(self._mean)
        self._block = [tuple(row) for row in out.tolist()]
        self._block_index = b

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Mean plus turbulence (3,) [m/s] at time t, world NED (plain floats: this runs at
        every RK4 stage)."""
        s = t / self._period if t > 0.0 else 0.0
        k = math.floor(s + 1e-9)
        frac = s - k if s > k else 0.0
        b, i = divmod(k, self.BLOCK)
        if b != self._block_index:
            self._load(b)
        (a0, a1, a2), (b0, b1, b2) = self._block[i], self._block[i + 1]
        return (a0 + frac * (b0 - a0), a1 + frac * (b1 - a1), a2 + frac * (b2 - a2))


def _chol(q: np.ndarray) -> np.ndarray:
    """A factor L with L L^T = q for a positive semi-definite q (eigen-decomposition: the
    Van Loan covariance of a short period is numerically semi-definite)."""
    vals, vecs = np.linalg.eigh(0.5 * (q + q.T))
    return vecs * np.sqrt(np.maximum(vals, 0.0))


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {where}; allowed: {names}")
    return cls(**dict(data))


def make_wind(spec: Mapping[str, Any] | WindField | None) -> WindField | None:
    """A :class:`WindField` from a mapping ``{mean: [..], turbulence: {...}}`` (None: no wind).

    Raises
    ------
    ConfigError
        Unknown keys or out-of-range values, in one line naming the key and what is allowed.
    """
    if spec is None or isinstance(spec, WindField):
        return spec
    if not isinstance(spec, Mapping):
        raise ConfigError(f"wind must be a mapping with keys {list(WindField.KEYS)}, got "
                          f"{type(spec).__name__}")
    if not spec:
        return None
    return _build(WindField, spec, "wind")


def drag_force(kt: tuple[float, float, float], wind: tuple[float, float, float]
               ) -> tuple[float, float, float]:
    """The force [N] world NED the wind adds through the linear drag: ``kt * w``."""
    return (kt[0] * wind[0], kt[1] * wind[1], kt[2] * wind[2])


__all__ = ["ALTITUDE_RANGE", "DrydenTurbulence", "W20_KNOTS", "WindField", "drag_force",
           "discretize_noise", "dryden_filters", "low_altitude_parameters", "make_wind"]
