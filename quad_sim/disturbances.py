"""Seeded, deterministic disturbances for the plant: input disturbances and external wrenches.

Every disturbance is a frozen dataclass (a *spec*) that is pure data. The plant turns each spec
into an *evaluator* -- a function of the absolute simulated time ``t`` [s] -- with
:meth:`InputDisturbance.evaluator` / :meth:`ExternalWrench.evaluator`. Random ones draw their
numbers from a counter-based scheme keyed on the sample index, so the value at time ``t``
depends only on ``t`` and the seeds, never on how the simulation was chunked into calls.

Seeds
-----
A random spec has its own ``seed`` (default 0). The plant mixes it with the plant's seed and the
spec's position in its list: the numpy ``SeedSequence`` entropy is
``(plant_seed, spec.seed, domain, index)`` with domain 0 for input disturbances and 1 for external
wrenches. Changing the plant seed (a Monte Carlo run index) therefore changes every random
disturbance, and two identical specs in one list still draw different numbers.

Input disturbances (added to the commanded u, before the motors saturate)
--------------------------------------------------------------------------
A list of them sums. Vectors of 4 entries are (u1 [N], u2 [N], u3 [N], u4 [N m]); a single number
is broadcast to all four. The plant evaluates them at the start of each internal sub-step
``t_k = t0 + k * dt_internal`` and holds the sum over the sub-step.

=========  ==============================================================================
kind       keys (``value``/``std``/``amplitude`` are 4-vectors or a number)
=========  ==============================================================================
constant   ``value``: bias added at all times (the paper's ``[0.1, 0.1, 0.1, 0.1]``).
step       ``value``; ``t_start`` [s] (added for ``t >= t_start``); optional ``t_end`` [s]
           (removed again for ``t >= t_end``; default never).
white      ``std`` (>= 0); ``period`` [s] (> 0; one Gaussian sample per period, held, keyed on
           ``floor(t / period)``); optional ``seed`` (int >= 0, default 0).
sine       ``amplitude``; ``frequency`` [Hz] (>= 0); optional ``phase`` [rad] (default 0):
           ``amplitude * sin(2 pi frequency t + phase)``.
=========  ==============================================================================

Example: ``{"kind": "white", "std": [0.05, 0.01, 0.01, 0.001], "period": 0.01, "seed": 3}``.

External wrenches (wind): force in world NED [N], torque in body FRD [N m]
---------------------------------------------------------------------------
A list of them sums. ``force`` / ``torque`` are 3-vectors (default zeros). The plant evaluates
them at the RK4 stage times, so smooth gusts are integrated to RK4 accuracy.

================  ========================================================================
kind              keys
================  ========================================================================
constant          ``force``, ``torque``: applied at all times.
constant_force    ``force`` only (alias of ``constant``).
constant_torque   ``torque`` only (alias of ``constant``).
step              ``force``, ``torque``; ``t_start`` [s]; optional ``t_end`` [s].
gust              ``force``, ``torque`` (peak values); ``t_start`` [s]; ``duration`` [s] (> 0):
                  the "1 - cos" gust ``peak * (1 - cos(2 pi (t - t_start) / duration)) / 2``
                  on ``[t_start, t_start + duration]``, zero elsewhere.
random_gusts      ``max_force``, ``max_torque`` (>= 0, per axis); ``interval`` [s] (> 0);
                  ``duration`` [s] (0 < duration <= interval); optional ``probability``
                  (0..1, default 1), ``t_start`` [s] (default 0), ``seed`` (default 0).
                  Time after ``t_start`` is cut into windows of length ``interval``; with the
                  given probability a window holds one 1 - cos gust of length ``duration``
                  starting at a uniformly random offset, with a peak drawn uniformly from
                  ``[-max, max]`` per axis.
white             ``force_std``, ``torque_std`` (>= 0, per axis); ``period`` [s]; optional
                  ``seed``: Gaussian turbulence held over each period.
================  ========================================================================

Example: ``{"kind": "gust", "force": [2.0, 0, 0], "t_start": 5, "duration": 2}``.

Use :func:`make_input_disturbance` / :func:`make_external` to build a spec from a mapping and
:func:`parse_input_disturbances` / :func:`parse_external` for a whole YAML list.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from quad_sim.errors import ConfigError

#: Tolerance [s] used when comparing a sub-step time with a switching time (t_start, t_end)
#: or a sample boundary, so that ``k * dt_internal`` rounding never moves a switch by a sub-step.
TIME_EPS = 1e-9

InputEvaluator = Callable[[float], tuple[float, float, float, float]]
WrenchEvaluator = Callable[[float], tuple[float, float, float, float, float, float]]

_TWO_PI = 2.0 * math.pi


# ------------------------------------------------------------------------------- validation
def _number(name: str, value: Any, *, minimum: float | None = None, strict: bool = False,
            maximum: float | None = None, allow_inf: bool = False) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise ConfigError(f"{name} must be {'>' if strict else '>='} {minimum}, got {value!r}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{name} must be <= {maximum}, got {value!r}")
    return v


def _vector(name: str, value: Any, n: int, *, nonnegative: bool = False) -> tuple[float, ...]:
    """A length-n tuple of finite floats; a single number is broadcast."""
    minimum = 0.0 if nonnegative else None
    if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
        return (_number(name, value, minimum=minimum),) * n
    try:
        seq = list(value)
    except TypeError:
        raise ConfigError(f"{name} must be a number or a sequence of {n} numbers, "
                          f"got {value!r}") from None
    if len(seq) != n:
        raise ConfigError(f"{name} must have {n} elements, got {len(seq)}")
    return tuple(_number(f"{name}[{i}]", v, minimum=minimum) for i, v in enumerate(seq))


def _seed(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def _zigzag(j: int) -> int:
    """Map any integer to a non-negative one (SeedSequence entropy must be >= 0)."""
    return 2 * j if j >= 0 else -2 * j - 1


def _from_mapping(cls: type, data: Mapping[str, Any], kinds: Sequence[str]) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"a {cls.__name__} spec must be a mapping, got {type(data).__name__}")
    data = dict(data)
    kind = data.pop("kind", kinds[0])
    if kind not in kinds:
        raise ConfigError(f"{cls.__name__} kind must be one of {list(kinds)}, got {kind!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} for a {kind!r} disturbance; "
                          f"allowed: {['kind'] + names}")
    try:
        return cls(**data)
    except TypeError as exc:  # a required key is missing
        raise ConfigError(f"bad {kind!r} disturbance {dict(data)!r}: {exc}; "
                          f"keys: {['kind'] + names}") from None


# ---------------------------------------------------------------------------- random numbers
class GaussianStream:
    """Standard-normal vectors ``z_j`` for any integer sample index ``j``, seeded and keyed on j.

    Samples are generated in blocks of ``block`` indices from
    ``SeedSequence(entropy + (zigzag(j // block),))``, so ``sample(j)`` is a pure function of
    ``(entropy, j)``: it does not depend on which other samples were drawn, or in which order.

    Parameters
    ----------
    entropy : tuple of int
        Non-negative integers identifying the stream.
    dim : int
        Length of each sample vector.
    block : int
        Samples generated per ``SeedSequence`` (a cost/memory trade-off only).
    """

    def __init__(self, entropy: Sequence[int], dim: int, block: int = 256) -> None:
        self._entropy = tuple(int(e) for e in entropy)
        self._dim = int(dim)
        self._block = int(block)
        self._cached_block: int | None = None
        self._cached: list[tuple[float, ...]] = []

    def sample(self, j: int) -> tuple[float, ...]:
        """The j-th standard-normal vector, shape (dim,), as a tuple of floats."""
        b, i = divmod(j, self._block)
        if b != self._cached_block:
            seq = np.random.SeedSequence(self._entropy + (_zigzag(b),))
            rng = np.random.Generator(np.random.PCG64(seq))
            self._cached = [tuple(row) for row in
                            rng.standard_normal((self._block, self._dim)).tolist()]
            self._cached_block = b
        return self._cached[i]


def _sample_index(t: float, period: float) -> int:
    return math.floor(t / period + TIME_EPS)


# ------------------------------------------------------------------------ input disturbances
class InputDisturbance:
    """Base class of the additive input disturbances d(t), shape (4,), added to the command u."""

    KINDS: ClassVar[tuple[str, ...]] = ()

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> InputEvaluator:
        """A function ``d(t) -> (d1, d2, d3, d4)`` of the absolute time t [s].

        Parameters
        ----------
        seed : int
            The plant's seed (mixed with the spec's own seed, if it has one).
        stream : sequence of int
            Extra entropy that tells streams apart (the plant passes (0, list index)).
        """
        raise NotImplementedError

    def at(self, t: float, seed: int = 0, stream: Sequence[int] = ()) -> np.ndarray:
        """d(t) as an array, shape (4,) (convenience for plots; builds a fresh evaluator)."""
        return np.array(self.evaluator(seed, stream)(float(t)))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "InputDisturbance":
        """Build from a mapping (``kind`` optional when called on a concrete class)."""
        if cls is InputDisturbance:
            return make_input_disturbance(data)
        return _from_mapping(cls, data, cls.KINDS)


@dataclass(frozen=True)
class ConstantInput(InputDisturbance):
    """Constant bias ``value`` added to u (u1 [N], u2 [N], u3 [N], u4 [N m])."""

    value: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    KINDS: ClassVar[tuple[str, ...]] = ("constant",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _vector("value", self.value, 4))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> InputEvaluator:
        v = self.value
        return lambda t: v


@dataclass(frozen=True)
class StepInput(InputDisturbance):
    """``value`` added for ``t_start <= t < t_end`` [s] (a step, or a pulse if t_end is set)."""

    value: tuple[float, float, float, float]
    t_start: float
    t_end: float = math.inf
    KINDS: ClassVar[tuple[str, ...]] = ("step",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _vector("value", self.value, 4))
        object.__setattr__(self, "t_start", _number("t_start", self.t_start))
        object.__setattr__(self, "t_end", _number("t_end", self.t_end, allow_inf=True,
                                                  minimum=self.t_start, strict=True))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> InputEvaluator:
        v, zero = self.value, (0.0, 0.0, 0.0, 0.0)
        t_on, t_off = self.t_start - TIME_EPS, self.t_end - TIME_EPS
        return lambda t: v if t_on <= t < t_off else zero


@dataclass(frozen=True)
class WhiteInput(InputDisturbance):
    """Zero-mean Gaussian noise with std ``std`` per input, a new sample every ``period`` [s].

    The sample index is ``floor(t / period)``; each sample is held for its period (band-limited
    white noise: its power spectral density is ``std^2 * period``).
    """

    std: tuple[float, float, float, float]
    period: float
    seed: int = 0
    KINDS: ClassVar[tuple[str, ...]] = ("white",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _vector("std", self.std, 4, nonnegative=True))
        object.__setattr__(self, "period", _number("period", self.period, minimum=0.0,
                                                   strict=True))
        object.__setattr__(self, "seed", _seed("seed", self.seed))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> InputEvaluator:
        gauss = GaussianStream((_seed("seed", seed), self.seed, *stream), 4)
        s1, s2, s3, s4 = self.std
        period = self.period

        def d(t: float) -> tuple[float, float, float, float]:
            z1, z2, z3, z4 = gauss.sample(_sample_index(t, period))
            return (s1 * z1, s2 * z2, s3 * z3, s4 * z4)
        return d


@dataclass(frozen=True)
class SineInput(InputDisturbance):
    """``amplitude * sin(2 pi frequency t + phase)``; frequency [Hz], phase [rad]."""

    amplitude: tuple[float, float, float, float]
    frequency: float
    phase: float = 0.0
    KINDS: ClassVar[tuple[str, ...]] = ("sine",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _vector("amplitude", self.amplitude, 4))
        object.__setattr__(self, "frequency", _number("frequency", self.frequency, minimum=0.0))
        object.__setattr__(self, "phase", _number("phase", self.phase))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> InputEvaluator:
        a1, a2, a3, a4 = self.amplitude
        w, phase = _TWO_PI * self.frequency, self.phase

        def d(t: float) -> tuple[float, float, float, float]:
            s = math.sin(w * t + phase)
            return (a1 * s, a2 * s, a3 * s, a4 * s)
        return d


_INPUT_KINDS: dict[str, type] = {k: c for c in (ConstantInput, StepInput, WhiteInput, SineInput)
                                 for k in c.KINDS}


def make_input_disturbance(spec: Mapping[str, Any] | InputDisturbance) -> InputDisturbance:
    """Build an input disturbance from a mapping with a ``kind`` key (specs pass through).

    Raises
    ------
    ConfigError
        Unknown kind, unknown or missing keys, or bad values.
    """
    if isinstance(spec, InputDisturbance):
        return spec
    if not isinstance(spec, Mapping):
        raise ConfigError(f"an input disturbance must be a mapping with a 'kind', got {spec!r}")
    kind = spec.get("kind")
    if kind not in _INPUT_KINDS:
        raise ConfigError(f"input disturbance kind must be one of {sorted(_INPUT_KINDS)}, "
                          f"got {kind!r}")
    return _from_mapping(_INPUT_KINDS[kind], spec, (kind,))


def parse_input_disturbances(specs: Sequence[Any] | None) -> tuple[InputDisturbance, ...]:
    """A YAML list (or None) of input disturbance mappings/specs -> tuple of specs."""
    if specs is None:
        return ()
    if isinstance(specs, (Mapping, str, bytes)) or not isinstance(specs, Sequence):
        raise ConfigError(f"input disturbances must be a list, got {type(specs).__name__}")
    return tuple(make_input_disturbance(s) for s in specs)


# --------------------------------------------------------------------------- external wrench
_ZERO3 = (0.0, 0.0, 0.0)
_ZERO6 = (0.0,) * 6


class ExternalWrench:
    """Base class of external wrenches: force in world NED [N], torque in body FRD [N m]."""

    KINDS: ClassVar[tuple[str, ...]] = ()

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        """A function ``w(t) -> (fx, fy, fz, tx, ty, tz)`` of the absolute time t [s]."""
        raise NotImplementedError

    def at(self, t: float, seed: int = 0, stream: Sequence[int] = ()) -> np.ndarray:
        """(force, torque) at time t as an array, shape (6,) (convenience for plots)."""
        return np.array(self.evaluator(seed, stream)(float(t)))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "ExternalWrench":
        """Build from a mapping (``kind`` optional when called on a concrete class)."""
        if cls is ExternalWrench:
            return make_external(data)
        return _from_mapping(cls, data, cls.KINDS)


@dataclass(frozen=True)
class ConstantWrench(ExternalWrench):
    """Constant force (world NED) [N] and torque (body FRD) [N m]."""

    force: tuple[float, float, float] = _ZERO3
    torque: tuple[float, float, float] = _ZERO3
    KINDS: ClassVar[tuple[str, ...]] = ("constant",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _vector("force", self.force, 3))
        object.__setattr__(self, "torque", _vector("torque", self.torque, 3))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        w = self.force + self.torque
        return lambda t: w


@dataclass(frozen=True)
class StepWrench(ExternalWrench):
    """Force/torque applied for ``t_start <= t < t_end`` [s]."""

    t_start: float
    force: tuple[float, float, float] = _ZERO3
    torque: tuple[float, float, float] = _ZERO3
    t_end: float = math.inf
    KINDS: ClassVar[tuple[str, ...]] = ("step",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _vector("force", self.force, 3))
        object.__setattr__(self, "torque", _vector("torque", self.torque, 3))
        object.__setattr__(self, "t_start", _number("t_start", self.t_start))
        object.__setattr__(self, "t_end", _number("t_end", self.t_end, allow_inf=True,
                                                  minimum=self.t_start, strict=True))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        w = self.force + self.torque
        t_on, t_off = self.t_start - TIME_EPS, self.t_end - TIME_EPS
        return lambda t: w if t_on <= t < t_off else _ZERO6


def _one_minus_cos(tau: float, duration: float) -> float:
    """The 1 - cos gust shape in [0, 1] at time tau into a gust of length duration."""
    if 0.0 <= tau <= duration:
        return 0.5 * (1.0 - math.cos(_TWO_PI * tau / duration))
    return 0.0


@dataclass(frozen=True)
class GustWrench(ExternalWrench):
    """A "1 - cos" gust with peak ``force``/``torque`` starting at ``t_start`` [s]."""

    t_start: float
    duration: float
    force: tuple[float, float, float] = _ZERO3
    torque: tuple[float, float, float] = _ZERO3
    KINDS: ClassVar[tuple[str, ...]] = ("gust",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _vector("force", self.force, 3))
        object.__setattr__(self, "torque", _vector("torque", self.torque, 3))
        object.__setattr__(self, "t_start", _number("t_start", self.t_start))
        object.__setattr__(self, "duration", _number("duration", self.duration, minimum=0.0,
                                                     strict=True))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        peak = self.force + self.torque
        t0, duration = self.t_start, self.duration

        def w(t: float) -> tuple[float, ...]:
            s = _one_minus_cos(t - t0, duration)
            return _ZERO6 if s == 0.0 else tuple(s * a for a in peak)
        return w


@dataclass(frozen=True)
class RandomGusts(ExternalWrench):
    """Seeded random 1 - cos gusts: at most one per window of length ``interval`` [s]."""

    interval: float
    duration: float
    max_force: tuple[float, float, float] = _ZERO3
    max_torque: tuple[float, float, float] = _ZERO3
    probability: float = 1.0
    t_start: float = 0.0
    seed: int = 0
    KINDS: ClassVar[tuple[str, ...]] = ("random_gusts",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_force", _vector("max_force", self.max_force, 3,
                                                      nonnegative=True))
        object.__setattr__(self, "max_torque", _vector("max_torque", self.max_torque, 3,
                                                       nonnegative=True))
        object.__setattr__(self, "interval", _number("interval", self.interval, minimum=0.0,
                                                     strict=True))
        object.__setattr__(self, "duration", _number("duration", self.duration, minimum=0.0,
                                                     strict=True, maximum=self.interval))
        object.__setattr__(self, "probability", _number("probability", self.probability,
                                                        minimum=0.0, maximum=1.0))
        object.__setattr__(self, "t_start", _number("t_start", self.t_start))
        object.__setattr__(self, "seed", _seed("seed", self.seed))

    def gust_in_window(self, window: int, seed: int = 0, stream: Sequence[int] = ()
                       ) -> tuple[float, tuple[float, ...]] | None:
        """The gust of one window: (start time [s], peak wrench (6,)) or None if there is none.

        A pure function of (seeds, stream, window index).
        """
        seq = np.random.SeedSequence((_seed("seed", seed), self.seed, *stream, _zigzag(window)))
        rng = np.random.Generator(np.random.PCG64(seq))
        occurs, offset, *signs = rng.random(8).tolist()
        if occurs >= self.probability:
            return None
        start = self.t_start + window * self.interval + offset * (self.interval - self.duration)
        peak = tuple((2.0 * s - 1.0) * m for s, m in zip(signs, self.max_force + self.max_torque))
        return start, peak

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        cache: dict[int, tuple[float, tuple[float, ...]] | None] = {}
        t0, interval, duration = self.t_start, self.interval, self.duration

        def w(t: float) -> tuple[float, ...]:
            if t < t0:
                return _ZERO6
            j = math.floor((t - t0) / interval)
            if j not in cache:
                if len(cache) > 8:   # keep memory bounded over long runs
                    cache.clear()
                cache[j] = self.gust_in_window(j, seed, stream)
            gust = cache[j]
            if gust is None:
                return _ZERO6
            s = _one_minus_cos(t - gust[0], duration)
            return _ZERO6 if s == 0.0 else tuple(s * a for a in gust[1])
        return w


@dataclass(frozen=True)
class WhiteWrench(ExternalWrench):
    """Gaussian turbulence: force/torque with per-axis std, a new sample every ``period`` [s]."""

    period: float
    force_std: tuple[float, float, float] = _ZERO3
    torque_std: tuple[float, float, float] = _ZERO3
    seed: int = 0
    KINDS: ClassVar[tuple[str, ...]] = ("white",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force_std", _vector("force_std", self.force_std, 3,
                                                      nonnegative=True))
        object.__setattr__(self, "torque_std", _vector("torque_std", self.torque_std, 3,
                                                       nonnegative=True))
        object.__setattr__(self, "period", _number("period", self.period, minimum=0.0,
                                                   strict=True))
        object.__setattr__(self, "seed", _seed("seed", self.seed))

    def evaluator(self, seed: int = 0, stream: Sequence[int] = ()) -> WrenchEvaluator:
        gauss = GaussianStream((_seed("seed", seed), self.seed, *stream), 6)
        std = self.force_std + self.torque_std
        period = self.period
        return lambda t: tuple(s * z for s, z in zip(std, gauss.sample(_sample_index(t, period))))


_WRENCH_CLASSES = (ConstantWrench, StepWrench, GustWrench, RandomGusts, WhiteWrench)
_WRENCH_KINDS: dict[str, type] = {k: c for c in _WRENCH_CLASSES for k in c.KINDS}
# Aliases restricting the keys of "constant".
_CONSTANT_ALIASES = {"constant_force": ("force",), "constant_torque": ("torque",)}


def make_external(spec: Mapping[str, Any] | ExternalWrench) -> ExternalWrench:
    """Build an external wrench from a mapping with a ``kind`` key (specs pass through).

    Raises
    ------
    ConfigError
        Unknown kind, unknown or missing keys, or bad values.
    """
    if isinstance(spec, ExternalWrench):
        return spec
    if not isinstance(spec, Mapping):
        raise ConfigError(f"an external wrench must be a mapping with a 'kind', got {spec!r}")
    kind = spec.get("kind")
    if kind in _CONSTANT_ALIASES:
        allowed = _CONSTANT_ALIASES[kind]
        unknown = sorted(set(spec) - {"kind", *allowed})
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} for a {kind!r} wrench; "
                              f"allowed: {['kind', *allowed]}")
        if allowed[0] not in spec:
            raise ConfigError(f"a {kind!r} wrench needs the key {allowed[0]!r}")
        return ConstantWrench(**{k: spec[k] for k in allowed})
    if kind not in _WRENCH_KINDS:
        raise ConfigError(f"external wrench kind must be one of "
                          f"{sorted([*_WRENCH_KINDS, *_CONSTANT_ALIASES])}, got {kind!r}")
    return _from_mapping(_WRENCH_KINDS[kind], spec, (kind,))


def parse_external(specs: Sequence[Any] | None) -> tuple[ExternalWrench, ...]:
    """A YAML list (or None) of external wrench mappings/specs -> tuple of specs."""
    if specs is None:
        return ()
    if isinstance(specs, (Mapping, str, bytes)) or not isinstance(specs, Sequence):
        raise ConfigError(f"external wrenches must be a list, got {type(specs).__name__}")
    return tuple(make_external(s) for s in specs)


__all__ = [
    "InputDisturbance", "ConstantInput", "StepInput", "WhiteInput", "SineInput",
    "ExternalWrench", "ConstantWrench", "StepWrench", "GustWrench", "RandomGusts", "WhiteWrench",
    "GaussianStream", "make_input_disturbance", "make_external", "parse_input_disturbances",
    "parse_external", "TIME_EPS",
]
