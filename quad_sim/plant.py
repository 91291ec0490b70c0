"""The nonlinear quadcopter plant: fixed-step RK4 of the 12-state model, one vehicle.

The physics is that of :func:`quad_sim.dynamics.state_derivative` (see ``docs/model.md``),
re-written on plain Python floats because numpy's per-call overhead (~1 us per tiny array
operation) would dominate a single 12-state vehicle: one 1 ms RK4 sub-step costs about 6 us
here (``bench/bench_plant.py``), i.e. > 100x real time. The vectorised numpy version for many
vehicles is :class:`quad_sim.batch.BatchPlant`.

What one call ``plant.step(x, u, dt)`` does, for each internal sub-step k of length
``dt_internal`` starting at the absolute time ``t_k = t0 + k * dt_internal``:

1. commanded input ``u`` (held over the whole call: zero-order hold) plus the sum of the input
   disturbances evaluated at ``t_k`` (held over the sub-step);
2. per-motor saturation: ``Omega_i^2 = clip(inverse_mixer(u), 0, omega_max^2)``; the motors
   produce ``mixer(Omega^2)`` and the residual rotor speed ``Omega_r`` (gyroscopics);
   with ``params.motor_time_constant = tau > 0`` each ``Omega_i^2`` follows its saturated
   command through a first-order lag, integrated exactly (exponential) inside the sub-step;
3. one classical RK4 step of the rigid body with the external wrench evaluated at the RK4
   stage times;
4. roll and yaw wrapped to (-pi, pi]; |theta| >= pi/2 - 1e-6 raises ModelValidityError.

Because every sub-step is evaluated from its integer index k, the result does not depend on how
the simulated time is chunked into calls: 25 calls with dt = 0.01 give bit-identical states to
one call with dt = 0.25.
"""

from __future__ import annotations

import math
import os
from functools import lru_cache
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quad_sim.disturbances import (ConstantInput, ConstantWrench, ExternalWrench,
                                   InputDisturbance, make_external, make_input_disturbance)
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import PAPER_VEHICLE, VehicleParams
from quad_sim.state import NU, NX, PHI, PSI, THETA
from quad_sim.wind import WindField, drag_force, make_wind

#: Margin [rad] kept from the ZYX Euler singularity: |theta| must stay below pi/2 - margin.
THETA_MARGIN = 1e-6
THETA_LIMIT = 0.5 * math.pi - THETA_MARGIN
_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: Relative tolerance for "dt is a multiple of dt_internal".
DT_RTOL = 1e-9

_isfinite = math.isfinite
_sqrt = math.sqrt

FloatDerivative = Callable[..., tuple[float, ...]]


# ---------------------------------------------------------------------------- small helpers
def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to (-pi, pi]."""
    if -_PI < angle <= _PI:
        return angle
    a = angle - _TWO_PI * round(angle / _TWO_PI)
    if a > _PI:
        a -= _TWO_PI
    elif a <= -_PI:
        a += _TWO_PI
    return a


def check_dt(dt: Any, dt_internal: float) -> int:
    """Number of internal sub-steps in dt; ConfigError unless dt is a positive multiple."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ConfigError(f"dt must be a number [s], got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"dt must be finite and > 0 [s], got {dt!r}")
    n = round(dt / dt_internal)
    if n < 1 or abs(n * dt_internal - dt) > DT_RTOL * dt:
        raise ConfigError(f"dt = {dt!r} s must be a positive multiple of dt_internal = "
                          f"{dt_internal!r} s (relative tolerance {DT_RTOL})")
    return n


def as_float_list(name: str, value: Any, n: int) -> list[float]:
    """value as a list of n floats; ConfigError for a wrong type or shape (not finiteness)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be an array of {n} numbers, got {value!r}") from None
    if a.shape != (n,):
        raise ConfigError(f"{name} must have shape ({n},), got shape {a.shape}")
    return a.tolist()


def _non_finite(values: Sequence[float]) -> list[int]:
    return [i for i, v in enumerate(values) if not math.isfinite(v)]


# ------------------------------------------------------------------ compiled sub-steps
#: Sub-steps the Python loop integrates in a process before a plant with ``compiled=None``
#: switches to the compiled ones (quad_sim.kernel): about what loading them costs (importing
#: numba and its cached kernels, 0.3-0.5 s; the Python loop takes ~3.7 us per sub-step), so a
#: process never spends more than about twice the best choice's time on the plant.
COMPILE_AFTER = 100_000
_KERNEL: dict[str, Any] = {"module": None, "missing": False, "python_substeps": 0}


def compiled_kernel() -> Any:
    """:mod:`quad_sim.kernel`, imported on the first call; None without numba, or when
    ``QUAD_SIM_NUMBA=0`` (then every plant runs its Python loop: the same states)."""
    if os.environ.get("QUAD_SIM_NUMBA", "") == "0":
        return None
    if _KERNEL["module"] is None and not _KERNEL["missing"]:
        try:
            from quad_sim import kernel
        except ImportError:
            _KERNEL["missing"] = True
        else:
            _KERNEL["module"] = kernel
    return _KERNEL["module"]


# ------------------------------------------------------------------ plain-float physics
def make_float_derivative(params: VehicleParams) -> FloatDerivative:
    """The rigid-body vector field of ``dynamics.state_derivative`` on plain floats.

    Returns a function ``f(vx, vy, vz, phi, theta, psi, p, q, r, u1, fx, fy, fz, mx, my, mz,
    hr)`` -> ``(ax, ay, az, phidot, thetadot, psidot, pdot, qdot, rdot)`` (the position
    derivative is the velocity itself), where the *drive* is

    * ``u1`` total rotor thrust [N] (along -z body),
    * ``fx, fy, fz`` external force in world NED [N],
    * ``mx, my, mz`` total non-inertial body moment [N m]: ``l u2 + tau_x``, ``l u3 + tau_y``,
      ``u4 + tau_z`` (rotor moments plus external torque),
    * ``hr = Ir * Omega_r`` rotor angular momentum along +z body [N m s].
    """
    m, g = params.mass, params.gravity
    ix, iy, iz = params.inertia
    ktx, kty, ktz = params.kt
    krx, kry, krz = params.kr
    iyz, izx, ixy = iy - iz, iz - ix, ix - iy
    sin, cos = math.sin, math.cos

    def f(vx: float, vy: float, vz: float, phi: float, theta: float, psi: float,
          p: float, q: float, r: float, u1: float, fx: float, fy: float, fz: float,
          mx: float, my: float, mz: float, hr: float) -> tuple[float, ...]:
        sphi, cphi = sin(phi), cos(phi)
        sth, cth = sin(theta), cos(theta)
        spsi, cpsi = sin(psi), cos(psi)
        # m a = R (0, 0, -u1) + m g e3 - kt v + F_ext (world NED; thrust along -z body).
        ax = (-u1 * (cphi * sth * cpsi + sphi * spsi) - ktx * vx + fx) / m
        ay = (-u1 * (cphi * sth * spsi - sphi * cpsi) - kty * vy + fy) / m
        az = (-u1 * cphi * cth - ktz * vz + fz) / m + g
        # I w' = M - w x (I w) - w x (0, 0, hr) - kr w (body FRD).
        pdot = (mx + iyz * q * r - q * hr - krx * p) / ix
        qdot = (my + izx * p * r + p * hr - kry * q) / iy
        rdot = (mz + ixy * p * q - krz * r) / iz
        # ZYX Euler kinematics.
        t = q * sphi + r * cphi
        return (ax, ay, az, p + t * sth / cth, q * cphi - r * sphi, t / cth, pdot, qdot, rdot)

    return f


@lru_cache(maxsize=64)
def _cached_float_derivative(params: VehicleParams) -> FloatDerivative:
    return make_float_derivative(params)


def float_state_derivative(x: Sequence[float], u: Sequence[float], params: VehicleParams,
                           omega_r: float = 0.0,
                           force: Sequence[float] = (0.0, 0.0, 0.0),
                           torque: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[float, ...]:
    """dx/dt, shape (12,) as a tuple, from the same plain-float code the plant integrates.

    Same arguments and meaning as :func:`quad_sim.dynamics.state_derivative` (u is the
    *applied* input).
    """
    vx, vy, vz, phi, theta, psi, p, q, r = (float(v) for v in x[3:12])
    u1, u2, u3, u4 = (float(v) for v in u)
    tx, ty, tz = (float(v) for v in torque)
    l = params.arm_length
    f = _cached_float_derivative(params)
    acc = f(vx, vy, vz, phi, theta, psi, p, q, r, u1, float(force[0]), float(force[1]),
            float(force[2]), l * u2 + tx, l * u3 + ty, u4 + tz, params.rotor_inertia * omega_r)
    return (vx, vy, vz) + acc


def rk4_substep(f: FloatDerivative, s: tuple[float, ...], h: float, da: tuple[float, ...],
                db: tuple[float, ...], dc: tuple[float, ...]) -> tuple[float, ...]:
    """One classical RK4 step of length h [s] of the 12-state model on plain floats.

    Parameters
    ----------
    f : callable
        From :func:`make_float_derivative`.
    s : tuple of 12 float
        State at the start of the step.
    da, db, dc : tuple of 8 float
        Drive ``(u1, fx, fy, fz, mx, my, mz, hr)`` at the start, middle and end of the step.
    """
    x, y, z, vx, vy, vz, phi, th, psi, p, q, r = s
    hh = 0.5 * h
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = f(vx, vy, vz, phi, th, psi, p, q, r, *da)
    vx1, vy1, vz1 = vx + hh * a0, vy + hh * a1, vz + hh * a2
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = f(
        vx1, vy1, vz1, phi + hh * a3, th + hh * a4, psi + hh * a5,
        p + hh * a6, q + hh * a7, r + hh * a8, *db)
    vx2, vy2, vz2 = vx + hh * b0, vy + hh * b1, vz + hh * b2
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = f(
        vx2, vy2, vz2, phi + hh * b3, th + hh * b4, psi + hh * b5,
        p + hh * b6, q + hh * b7, r + hh * b8, *db)
    vx3, vy3, vz3 = vx + h * c0, vy + h * c1, vz + h * c2
    d0, d1, d2, d3, d4, d5, d6, d7, d8 = f(
        vx3, vy3, vz3, phi + h * c3, th + h * c4, psi + h * c5,
        p + h * c6, q + h * c7, r + h * c8, *dc)
    h6 = h / 6.0
    return (x + h6 * (vx + 2.0 * (vx1 + vx2) + vx3),
            y + h6 * (vy + 2.0 * (vy1 + vy2) + vy3),
            z + h6 * (vz + 2.0 * (vz1 + vz2) + vz3),
            vx + h6 * (a0 + 2.0 * (b0 + c0) + d0),
            vy + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            vz + h6 * (a2 + 2.0 * (b2 + c2) + d2),
            phi + h6 * (a3 + 2.0 * (b3 + c3) + d3),
            th + h6 * (a4 + 2.0 * (b4 + c4) + d4),
            psi + h6 * (a5 + 2.0 * (b5 + c5) + d5),
            p + h6 * (a6 + 2.0 * (b6 + c6) + d6),
            q + h6 * (a7 + 2.0 * (b7 + c7) + d7),
            r + h6 * (a8 + 2.0 * (b8 + c8) + d8))


def saturated_omega_sq(u1: float, u2: float, u3: float, u4: float, kf: float, km: float,
                       w_max: float) -> tuple[float, float, float, float]:
    """Inverse mixer (same formulas as ``dynamics.inverse_mixer``) clipped to [0, w_max].

    w_max = omega_max^2 [rad^2/s^2]; returns the four Omega_i^2.
    """
    a = u1 / kf          # W1 + W2 + W3 + W4
    b = u4 / km          # W1 - W2 + W3 - W4
    s13 = 0.5 * (a + b)  # W1 + W3
    s24 = 0.5 * (a - b)  # W2 + W4
    d13 = u3 / kf        # W1 - W3
    d42 = u2 / kf        # W4 - W2
    w1, w2 = 0.5 * (s13 + d13), 0.5 * (s24 - d42)
    w3, w4 = 0.5 * (s13 - d13), 0.5 * (s24 + d42)
    # min/max chains rather than if-tests: NaN-free inputs are guaranteed by the caller.
    return (min(max(w1, 0.0), w_max), min(max(w2, 0.0), w_max),
            min(max(w3, 0.0), w_max), min(max(w4, 0.0), w_max))


def mix(w1: float, w2: float, w3: float, w4: float, kf: float, km: float
        ) -> tuple[float, float, float, float]:
    """Eqs. 1-4 (same formulas as ``dynamics.mixer``): Omega_i^2 -> (u1, u2, u3, u4)."""
    return (kf * (w1 + w2 + w3 + w4), kf * (w4 - w2), kf * (w1 - w3), km * (w1 - w2 + w3 - w4))


# ---------------------------------------------------------------------------- the plant
class Plant:
    """One simulated quadcopter: fixed-step RK4 of the nonlinear 12-state model.

    Parameters
    ----------
    params : VehicleParams
        The *true* vehicle (apply model uncertainty with ``VehicleParams.scaled()`` here; the
        controller keeps the nominal parameters). ``params.motor_time_constant > 0`` enables
        the first-order motor lag on Omega_i^2.
    dt_internal : float
        RK4 step [s] (default 1 ms). Every ``step(dt)`` must be a multiple of it.
    input_disturbances : sequence of InputDisturbance or mapping
        Added (summed) to the commanded u before the motors saturate.
    external : sequence of ExternalWrench or mapping
        External force (world NED) / torque (body FRD), summed.
    seed : int
        Plant seed (>= 0) mixed into every random disturbance (see ``quad_sim.disturbances``).
    wind : WindField or mapping or None
        The air's velocity (:mod:`quad_sim.wind`): the drag acts on the airspeed, so the wind
        adds the world force ``kt * w(t)``. A steady wind keeps the compiled sub-steps.
    t0 : float
        Initial simulated time [s].
    compiled : bool or None
        Integrate the sub-steps with :mod:`quad_sim.kernel` (numba; the same states bit for
        bit) whenever no disturbance needs a Python call per sub-step. None (default): once
        the Python loop has integrated :data:`COMPILE_AFTER` sub-steps in this process, or at
        once if another plant already loaded the kernels. ``QUAD_SIM_NUMBA=1`` makes None
        mean True, ``QUAD_SIM_NUMBA=0`` forbids it; without numba the Python loop runs.

    Attributes
    ----------
    t : float
        Current simulated time [s] (``t0 + k * dt_internal`` after k sub-steps).
    last_applied_input : ndarray, shape (4,)
        What the saturated motors produced on the last sub-step (at its end when the motor lag
        is on); zeros before the first step.
    last_rotor_speeds : ndarray, shape (4,)
        The matching rotor speeds Omega_i [rad/s].
    last_disturbed_input : ndarray, shape (4,)
        Commanded u plus input disturbances on the last sub-step (before saturation).
    """

    def __init__(self, params: VehicleParams = PAPER_VEHICLE, dt_internal: float = 1e-3,
                 input_disturbances: Sequence[InputDisturbance | Mapping[str, Any]] = (),
                 external: Sequence[ExternalWrench | Mapping[str, Any]] = (),
                 seed: int = 0, t0: float = 0.0, compiled: bool | None = None,
                 wind: WindField | Mapping[str, Any] | None = None) -> None:
        if compiled not in (None, True, False):
            raise ConfigError(f"compiled must be True, False or None, got {compiled!r}")
        if not isinstance(params, VehicleParams):
            raise ConfigError(f"params must be a VehicleParams, got {type(params).__name__}")
        try:
            h = float(dt_internal)
        except (TypeError, ValueError):
            raise ConfigError(f"dt_internal must be a number [s], got {dt_internal!r}") from None
        if not (math.isfinite(h) and h > 0.0):
            raise ConfigError(f"dt_internal must be finite and > 0 [s], got {dt_internal!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        for name, specs in (("input_disturbances", input_disturbances), ("external", external)):
            if isinstance(specs, (Mapping, str, bytes)) or not isinstance(specs, Sequence):
                raise ConfigError(f"{name} must be a sequence of specs, got {specs!r}")
        self._params = params
        self._h = h
        self._seed = int(seed)
        self._inputs = tuple(make_input_disturbance(d) for d in input_disturbances)
        self._external = tuple(make_external(w) for w in external)
        self._wind = make_wind(wind)
        self._f = make_float_derivative(params)
        tau = params.motor_time_constant
        # Exact decay factors of the first-order lag over half and a whole sub-step.
        self._lag = tau > 0.0
        self._e_half = math.exp(-0.5 * h / tau) if self._lag else 0.0
        self._e_full = math.exp(-h / tau) if self._lag else 0.0
        if compiled is None and os.environ.get("QUAD_SIM_NUMBA", "") == "1":
            compiled = True
        self._policy = compiled
        self._kernel: Any = None           # quad_sim.kernel once this plant uses it
        self._coefficients: np.ndarray | None = None
        self.reset(t0)

    # ------------------------------------------------------------------ properties
    @property
    def params(self) -> VehicleParams:
        """The plant's (true) vehicle parameters."""
        return self._params

    @property
    def dt_internal(self) -> float:
        """Internal RK4 step [s]."""
        return self._h

    @property
    def seed(self) -> int:
        """The plant seed."""
        return self._seed

    @property
    def input_disturbances(self) -> tuple[InputDisturbance, ...]:
        """The input disturbance specs (summed)."""
        return self._inputs

    @property
    def wind(self) -> WindField | None:
        """The wind field (None: still air)."""
        return self._wind

    @property
    def external(self) -> tuple[ExternalWrench, ...]:
        """The external wrench specs (summed)."""
        return self._external

    @property
    def t(self) -> float:
        """Current simulated time [s]."""
        return self._t0 + self._k * self._h

    @property
    def last_applied_input(self) -> np.ndarray:
        """(4,) inputs the saturated motors produced on the last sub-step (N, N, N, N m)."""
        return np.array(mix(*self._last_w, self._params.kf, self._params.km)
                        if self._stepped else (0.0,) * NU)

    @property
    def last_rotor_speeds(self) -> np.ndarray:
        """(4,) rotor speeds Omega_i [rad/s] on the last sub-step."""
        return np.sqrt(np.array(self._last_w))

    @property
    def last_disturbed_input(self) -> np.ndarray:
        """(4,) commanded u + input disturbances on the last sub-step (before saturation)."""
        return np.array(self._last_cmd)

    @property
    def motor_state(self) -> np.ndarray | None:
        """(4,) lagged Omega_i^2 [rad^2/s^2], or None (lag off, or before the first step)."""
        return None if self._lag_w is None else np.array(self._lag_w)

    # ------------------------------------------------------------------ control
    def reset(self, t0: float = 0.0, *, rotor_speeds: Sequence[float] | None = None) -> None:
        """Restart at time t0 [s]: sub-step counter, motor-lag state and noise generators.

        Parameters
        ----------
        t0 : float
            New simulated time [s].
        rotor_speeds : array_like, shape (4,), optional
            Initial rotor speeds [rad/s] of the motor lag (only with the lag on). By default the
            lag starts in steady state at the first sub-step's saturated command.
        """
        try:
            t0 = float(t0)
        except (TypeError, ValueError):
            raise ConfigError(f"t0 must be a number [s], got {t0!r}") from None
        if not math.isfinite(t0):
            raise ConfigError(f"t0 must be finite [s], got {t0!r}")
        self._t0 = t0
        self._k = 0
        self._lag_w: tuple[float, ...] | None = None
        if rotor_speeds is not None:
            if not self._lag:
                raise ConfigError("rotor_speeds can only be set with motor_time_constant > 0")
            w = as_float_list("rotor_speeds", rotor_speeds, NU)
            omax = self._params.omega_max
            if not all(math.isfinite(v) and 0.0 <= v <= omax for v in w):
                raise ConfigError(f"rotor_speeds must lie in [0, {omax}] rad/s, got {w}")
            self._lag_w = tuple(v * v for v in w)
        # Split constant disturbances off: they are summed once instead of every sub-step.
        const_u = [0.0] * NU
        self._input_evals = []
        for i, d in enumerate(self._inputs):
            if isinstance(d, ConstantInput):
                const_u = [a + b for a, b in zip(const_u, d.value)]
            else:
                self._input_evals.append(d.evaluator(self._seed, (0, i)))
        const_w = [0.0] * 6
        self._wrench_evals = []
        for i, w in enumerate(self._external):
            if isinstance(w, ConstantWrench):
                const_w = [a + b for a, b in zip(const_w, w.force + w.torque)]
            else:
                self._wrench_evals.append(w.evaluator(self._seed, (1, i)))
        if self._wind is not None:
            kt = self._params.kt
            if self._wind.steady:
                force = drag_force(kt, self._wind.mean)
                const_w = [a + b for a, b in zip(const_w, force + (0.0, 0.0, 0.0))]
            else:
                air = self._wind.evaluator(self._seed)
                self._wrench_evals.append(
                    lambda t: drag_force(kt, air(t)) + (0.0, 0.0, 0.0))
        self._const_u = tuple(const_u)
        self._const_w = tuple(const_w)
        self._stepped = False
        self._sat_cache: tuple[Any, ...] = (None, (), ())
        # Compiled sub-steps are possible when no disturbance needs a Python call per sub-step.
        self._compilable = not (self._input_evals or self._wrench_evals)
        self._wrench_const = np.array(self._const_w, dtype=float)
        self._lag_drive = np.zeros(8)
        self._kernel_args: tuple[Any, ...] = (None, None, None)
        self._n_cache: dict[float, int] = {}
        self._last_w: tuple[float, ...] = (0.0,) * NU
        self._last_cmd: tuple[float, ...] = (0.0,) * NU

    def _wrench(self, t: float) -> tuple[float, ...]:
        w = self._const_w
        for ev in self._wrench_evals:
            w = tuple(a + b for a, b in zip(w, ev(t)))
        return w

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Integrate from ``self.t`` to ``self.t + dt`` holding the commanded u (ZOH).

        Parameters
        ----------
        x : array_like, shape (12,)
            State at ``self.t`` (NED/FRD, SI units).
        u : array_like, shape (4,)
            Commanded input (u1 [N], u2 [N], u3 [N], u4 [N m]) before disturbances/saturation.
        dt : float
            Duration [s]; a positive multiple of ``dt_internal`` (relative tolerance 1e-9).

        Returns
        -------
        ndarray, shape (12,)
            State at ``self.t + dt`` (roll and yaw in (-pi, pi]). ``self.t`` is advanced.

        Raises
        ------
        ConfigError
            Wrong shape/type of x or u, non-finite u, or a bad dt.
        ModelValidityError
            Non-finite state, or |theta| >= pi/2 - 1e-6 (at entry or during the step). On error
            the plant's time and motor state are left unchanged.
        """
        s = as_float_list("state x", x, NX)
        if not all(map(_isfinite, s)):
            raise ModelValidityError(f"state x has non-finite entries at indices "
                                     f"{_non_finite(s)}: {s}")
        if not -THETA_LIMIT < s[THETA] < THETA_LIMIT:
            raise ModelValidityError(
                f"pitch theta = {s[THETA]!r} rad is outside the model's validity region "
                f"|theta| < pi/2 - {THETA_MARGIN} (ZYX Euler singularity)")
        s[PHI] = wrap_angle(s[PHI])
        s[PSI] = wrap_angle(s[PSI])
        uc = as_float_list("input u", u, NU)
        if not all(map(_isfinite, uc)):
            raise ConfigError(f"input u must be finite, got {uc}")
        n = self._n_cache.get(dt) if isinstance(dt, float) else None
        if n is None:
            n = check_dt(dt, self._h)
            if isinstance(dt, float) and len(self._n_cache) < 16:
                self._n_cache[dt] = n
        if self._compilable and (self._kernel is not None or self._use_kernel()):
            return self._integrate_compiled(s, uc, n)
        out = np.array(self._integrate(tuple(s), tuple(uc), n))
        _KERNEL["python_substeps"] += n
        return out

    @property
    def compiled(self) -> bool:
        """True once this plant integrates with the compiled sub-steps (quad_sim.kernel)."""
        return self._kernel is not None

    def _use_kernel(self) -> bool:
        """Whether to switch to the compiled sub-steps now (see ``compiled``)."""
        if self._policy is False:
            return False
        if (self._policy is None and (_KERNEL["module"] is None
                                      or os.environ.get("QUAD_SIM_NUMBA", "") == "0")
                and _KERNEL["python_substeps"] < COMPILE_AFTER):
            return False
        module = compiled_kernel()
        if module is None:
            self._policy = False
            return False
        self._kernel = module
        self._coefficients = module.coefficients(self._params, THETA_LIMIT)
        return True

    def _integrate_compiled(self, s: list[float], uc: list[float], n: int) -> np.ndarray:
        """:meth:`_integrate` for a drive without Python callables, in quad_sim.kernel: the
        command, its saturation and the first drive here (the same code), the sub-steps
        compiled; the same states, errors and plant state afterwards."""
        prm = self._params
        c1, c2, c3, c4 = self._const_u
        u1, u2, u3, u4 = uc
        cmd = (u1 + c1, u2 + c2, u3 + c3, u4 + c4)
        last_cmd, w_target, drive = self._sat_cache
        if cmd != last_cmd:
            if not all(map(_isfinite, cmd)):
                raise ConfigError(f"disturbed input {cmd} is non-finite at t = "
                                  f"{self._t0 + self._k * self._h!r} s")
            w_target = saturated_omega_sq(*cmd, prm.kf, prm.km, prm.omega_max ** 2)
            drive = (None if self._lag else self._drive(w_target, self._const_w))
        if self._kernel_args[0] != cmd:
            self._kernel_args = (cmd, np.array(w_target),
                                 self._lag_drive if drive is None else np.array(drive))
        _, w_array, drive_array = self._kernel_args
        x = np.array(s)
        lag_w = (np.array(w_target if self._lag_w is None else self._lag_w) if self._lag
                 else self._lag_drive[:4])
        failed = self._kernel.integrate(self._coefficients, x, n, self._h, drive_array,
                                        lag_w, w_array, self._wrench_const, self._e_half,
                                        self._e_full, self._lag)
        if failed >= 0:
            t = self._t0 + (self._k + failed) * self._h
            raise ModelValidityError(
                f"pitch theta = {float(x[THETA])!r} rad left the model's validity region "
                f"|theta| < pi/2 - {THETA_MARGIN} at t = {t + self._h!r} s (state "
                f"{tuple(x.tolist())})")
        if not math.isfinite(x.sum()):
            out = x.tolist()
            raise ModelValidityError(
                f"state became non-finite (indices {_non_finite(out)}) between "
                f"t = {self._t0 + self._k * self._h!r} s and "
                f"{self._t0 + (self._k + n) * self._h!r} s: {tuple(out)}")
        self._k += n
        if self._lag:
            self._lag_w = self._last_w = tuple(lag_w.tolist())
        else:
            self._last_w = w_target
            self._sat_cache = (cmd, w_target, drive)
        self._last_cmd = cmd
        self._stepped = True
        return x

    # ------------------------------------------------------------------ integration
    def _drive(self, w: tuple[float, ...], wr: tuple[float, ...]) -> tuple[float, ...]:
        """Omega_i^2 and external wrench -> the drive tuple of :func:`make_float_derivative`.

        Same arithmetic as ``mix`` (eqs. 1-4) followed by the rotor moments ``l u2``, ``l u3``,
        ``u4`` and the rotor angular momentum ``Ir Omega_r`` along +z body.
        """
        kf, l = self._params.kf, self._params.arm_length
        w1, w2, w3, w4 = w
        fx, fy, fz, tx, ty, tz = wr
        return (kf * (w1 + w2 + w3 + w4), fx, fy, fz, l * (kf * (w4 - w2)) + tx,
                l * (kf * (w1 - w3)) + ty, self._params.km * (w1 - w2 + w3 - w4) + tz,
                self._params.rotor_inertia * (-_sqrt(w1) + _sqrt(w2) - _sqrt(w3) + _sqrt(w4)))

    def _integrate(self, s: tuple[float, ...], uc: tuple[float, ...], n: int
                   ) -> tuple[float, ...]:
        prm = self._params
        f, h, t0, k0 = self._f, self._h, self._t0, self._k
        kf, km, w_max = prm.kf, prm.km, prm.omega_max ** 2
        lag, e_half, e_full, lag_w = self._lag, self._e_half, self._e_full, self._lag_w
        input_evals, wrench_evals = self._input_evals, self._wrench_evals
        drive_of, wrench_at = self._drive, self._wrench
        c1, c2, c3, c4 = self._const_u
        u1, u2, u3, u4 = uc
        cmd = (u1 + c1, u2 + c2, u3 + c3, u4 + c4)
        wr_a = wr_b = wr_c = self._const_w
        # Saturation and drive of the last command are cached across calls (a pure function
        # of the command, so caching cannot change any result).
        last_cmd, w_target, drive_c = self._sat_cache
        drive_a = drive_b = drive_c
        for k in range(k0, k0 + n):
            t = t0 + k * h
            if input_evals:
                d1, d2, d3, d4 = uc
                for ev in input_evals:
                    e1, e2, e3, e4 = ev(t)
                    d1, d2, d3, d4 = d1 + e1, d2 + e2, d3 + e3, d4 + e4
                cmd = (d1 + c1, d2 + c2, d3 + c3, d4 + c4)
            changed = cmd != last_cmd
            if changed:
                if not all(map(_isfinite, cmd)):
                    raise ConfigError(f"disturbed input {cmd} is non-finite at t = {t!r} s")
                w_target = saturated_omega_sq(*cmd, kf, km, w_max)
                last_cmd = cmd
            if wrench_evals:
                wr_a, wr_b, wr_c = wrench_at(t), wrench_at(t + 0.5 * h), wrench_at(t + h)
            if lag:
                # Exact solution of W' = (W_target - W) / tau over the sub-step (ZOH target).
                t1, t2, t3, t4 = w_target
                a1, a2, a3, a4 = w_target if lag_w is None else lag_w
                w_b = (t1 + (a1 - t1) * e_half, t2 + (a2 - t2) * e_half,
                       t3 + (a3 - t3) * e_half, t4 + (a4 - t4) * e_half)
                w_c = (t1 + (a1 - t1) * e_full, t2 + (a2 - t2) * e_full,
                       t3 + (a3 - t3) * e_full, t4 + (a4 - t4) * e_full)
                # Stage a is the previous sub-step's end (same W, same wrench time).
                drive_a = drive_c if k > k0 else drive_of((a1, a2, a3, a4), wr_a)
                drive_b, drive_c = drive_of(w_b, wr_b), drive_of(w_c, wr_c)
                lag_w = w_c
            elif wrench_evals:
                drive_a, drive_b, drive_c = (drive_of(w_target, wr_a), drive_of(w_target, wr_b),
                                             drive_of(w_target, wr_c))
            elif changed:
                drive_a = drive_b = drive_c = drive_of(w_target, wr_a)

            s = rk4_substep(f, s, h, drive_a, drive_b, drive_c)

            x, y, z, vx, vy, vz, phi, theta, psi, p, q, r = s
            if not -THETA_LIMIT < theta < THETA_LIMIT:
                raise ModelValidityError(
                    f"pitch theta = {theta!r} rad left the model's validity region "
                    f"|theta| < pi/2 - {THETA_MARGIN} at t = {t + h!r} s (state {s})")
            if phi > _PI or phi <= -_PI or psi > _PI or psi <= -_PI:
                s = (x, y, z, vx, vy, vz, wrap_angle(phi), theta, wrap_angle(psi), p, q, r)

        if not all(map(_isfinite, s)):
            raise ModelValidityError(
                f"state became non-finite (indices {_non_finite(s)}) between "
                f"t = {t0 + k0 * h!r} s and {t0 + (k0 + n) * h!r} s: {s}")
        # Commit only after success, so that an error leaves the plant as it was.
        self._k = k0 + n
        self._lag_w = lag_w
        self._last_w = lag_w if lag else w_target
        self._last_cmd = cmd
        self._stepped = True
        if not (lag or wrench_evals):
            self._sat_cache = (last_cmd, w_target, drive_c)
        return s


__all__ = ["COMPILE_AFTER", "Plant", "compiled_kernel", "wrap_angle", "make_float_derivative",
           "float_state_derivative", "rk4_substep", "saturated_omega_sq", "mix", "check_dt",
           "THETA_LIMIT", "THETA_MARGIN"]
