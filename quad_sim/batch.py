"""Vectorised plant: many vehicles at once (Monte Carlo), same physics as :class:`Plant`.

States are ``(n, 12)`` arrays, inputs ``(n, 4)``. Internally every state component is a
contiguous ``(n,)`` array so that each operation of the equations is one numpy call over all
vehicles; throughput is a few million vehicle-steps per second for 10,000 vehicles
(``bench/bench_plant.py``).

Differences from the single-vehicle :class:`quad_sim.plant.Plant` (same equations, same RK4,
same per-motor saturation, same exact motor lag, same angle wrapping and validity checks):

* no disturbance objects: add input disturbances to ``U`` yourself (they enter before the motors
  saturate, exactly as in ``Plant``) and pass the external wrench as ``force`` / ``torque``;
  both are held over the whole call (zero-order hold at the call period);
* each vehicle may have its own :class:`VehicleParams` (model uncertainty per Monte Carlo
  sample);
* ``on_invalid="flag"`` freezes a vehicle that leaves the model's validity region instead of
  raising, and records it in :attr:`BatchPlant.valid`.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import PAPER_VEHICLE, VehicleParams
from quad_sim.plant import THETA_LIMIT, THETA_MARGIN, check_dt
from quad_sim.state import NU, NX, PHI, PSI, THETA

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] to (-pi, pi] elementwise (same arithmetic as ``plant.wrap_angle``)."""
    a = np.asarray(a, dtype=float)
    out = np.where((a > -_PI) & (a <= _PI), a, a - _TWO_PI * np.round(a / _TWO_PI))
    out = np.where(out > _PI, out - _TWO_PI, out)
    return np.where(out <= -_PI, out + _TWO_PI, out)


class _Coefficients:
    """Vehicle constants as floats (one vehicle type) or (n,) arrays (one per vehicle)."""

    NAMES = ("m", "g", "l", "ix", "iy", "iz", "ktx", "kty", "ktz", "krx", "kry", "krz", "ir",
             "kf", "km", "w_max", "tau")

    def __init__(self, params: Sequence[VehicleParams]) -> None:
        rows = [(p.mass, p.gravity, p.arm_length, *p.inertia, *p.kt, *p.kr, p.rotor_inertia,
                 p.kf, p.km, p.omega_max ** 2, p.motor_time_constant) for p in params]
        cols = np.array(rows, dtype=float).T
        for name, col in zip(self.NAMES, cols):
            setattr(self, name, float(col[0]) if len(rows) == 1 else col.copy())
        self.iyz, self.izx, self.ixy = self.iy - self.iz, self.iz - self.ix, self.ix - self.iy


class BatchPlant:
    """n vehicles integrated together with fixed-step RK4 (numpy, vectorised over vehicles).

    Parameters
    ----------
    params : VehicleParams or sequence of n VehicleParams
        One vehicle type for all, or one per vehicle (e.g. ``nominal.scaled(...)`` samples).
    dt_internal : float
        RK4 step [s]; every ``step(dt)`` must be a multiple of it.
    n : int
        Number of vehicles (must match ``len(params)`` when a sequence is given).
    on_invalid : {"raise", "flag"}
        What to do when a vehicle leaves the validity region (non-finite state or
        |theta| >= pi/2 - 1e-6): raise ModelValidityError (nothing is changed), or freeze that
        vehicle at its last valid state and clear its entry in :attr:`valid`.
    t0 : float
        Initial simulated time [s].

    Attributes
    ----------
    t : float
        Current simulated time [s].
    valid : ndarray of bool, shape (n,)
        False for vehicles frozen by ``on_invalid="flag"``.
    last_applied_input, last_rotor_speeds : ndarray, shape (n, 4)
        As in ``Plant`` (N, N, N, N m; rad/s).
    """

    def __init__(self, params: VehicleParams | Sequence[VehicleParams] = PAPER_VEHICLE,
                 dt_internal: float = 1e-3, n: int = 1, *, on_invalid: str = "raise",
                 t0: float = 0.0) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError(f"n must be a positive integer (number of vehicles), got {n!r}")
        n = int(n)
        if isinstance(params, VehicleParams):
            plist = [params]
        else:
            plist = list(params)
            if len(plist) != n or not all(isinstance(p, VehicleParams) for p in plist):
                raise ConfigError(f"params must be a VehicleParams or a sequence of n = {n} "
                                  f"VehicleParams, got {len(plist)} items")
        try:
            h = float(dt_internal)
        except (TypeError, ValueError):
            raise ConfigError(f"dt_internal must be a number [s], got {dt_internal!r}") from None
        if not (math.isfinite(h) and h > 0.0):
            raise ConfigError(f"dt_internal must be finite and > 0 [s], got {dt_internal!r}")
        if on_invalid not in ("raise", "flag"):
            raise ConfigError(f"on_invalid must be 'raise' or 'flag', got {on_invalid!r}")
        self._n = n
        self._h = h
        self._on_invalid = on_invalid
        self._params = tuple(plist) if len(plist) > 1 else plist[0]
        self._c = _Coefficients(plist)
        tau = np.broadcast_to(np.asarray(self._c.tau, dtype=float), (n,))
        self._lag = bool(np.any(tau > 0.0))
        self._has_lag = tau > 0.0
        with np.errstate(divide="ignore"):
            # tau = 0 -> factor 0: that motor follows its command instantly (no lag).
            self._e_half = np.where(tau > 0.0, np.exp(-0.5 * h / np.where(tau > 0, tau, 1.0)),
                                    0.0)
            self._e_full = np.where(tau > 0.0, np.exp(-h / np.where(tau > 0, tau, 1.0)), 0.0)
        self.reset(t0)

    # ------------------------------------------------------------------ properties
    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self._n

    @property
    def params(self) -> VehicleParams | tuple[VehicleParams, ...]:
        """The vehicle parameters (one, or one per vehicle)."""
        return self._params

    @property
    def dt_internal(self) -> float:
        """Internal RK4 step [s]."""
        return self._h

    @property
    def t(self) -> float:
        """Current simulated time [s]."""
        return self._t0 + self._k * self._h

    @property
    def valid(self) -> np.ndarray:
        """(n,) bool: False for vehicles frozen after leaving the validity region."""
        return self._valid.copy()

    @property
    def last_applied_input(self) -> np.ndarray:
        """(n, 4) inputs the saturated motors produced on the last sub-step."""
        c = self._c
        w1, w2, w3, w4 = self._last_w
        return np.stack([c.kf * (w1 + w2 + w3 + w4), c.kf * (w4 - w2), c.kf * (w1 - w3),
                         c.km * (w1 - w2 + w3 - w4)], axis=1)

    @property
    def last_rotor_speeds(self) -> np.ndarray:
        """(n, 4) rotor speeds Omega_i [rad/s] on the last sub-step."""
        return np.sqrt(np.stack(self._last_w, axis=1))

    @property
    def motor_state(self) -> np.ndarray | None:
        """(n, 4) lagged Omega_i^2 [rad^2/s^2], or None (no lag, or before the first step)."""
        return None if self._lag_w is None else np.stack(self._lag_w, axis=1)

    def reset(self, t0: float = 0.0) -> None:
        """Restart at time t0 [s]: time, validity flags and motor-lag state."""
        try:
            t0 = float(t0)
        except (TypeError, ValueError):
            raise ConfigError(f"t0 must be a number [s], got {t0!r}") from None
        if not math.isfinite(t0):
            raise ConfigError(f"t0 must be finite [s], got {t0!r}")
        self._t0 = t0
        self._k = 0
        self._valid = np.ones(self._n, dtype=bool)
        self._lag_w: tuple[np.ndarray, ...] | None = None
        self._last_w = tuple(np.zeros(self._n) for _ in range(NU))

    # ------------------------------------------------------------------ physics
    def _derivative(self, vx: np.ndarray, vy: np.ndarray, vz: np.ndarray, phi: np.ndarray,
                    theta: np.ndarray, psi: np.ndarray, p: np.ndarray, q: np.ndarray,
                    r: np.ndarray, drive: tuple[Any, ...]) -> tuple[np.ndarray, ...]:
        """Same equations as ``plant.make_float_derivative``, elementwise over vehicles."""
        c = self._c
        u1, fx, fy, fz, mx, my, mz, hr = drive
        sphi, cphi = np.sin(phi), np.cos(phi)
        sth, cth = np.sin(theta), np.cos(theta)
        spsi, cpsi = np.sin(psi), np.cos(psi)
        ax = (-u1 * (cphi * sth * cpsi + sphi * spsi) - c.ktx * vx + fx) / c.m
        ay = (-u1 * (cphi * sth * spsi - sphi * cpsi) - c.kty * vy + fy) / c.m
        az = (-u1 * cphi * cth - c.ktz * vz + fz) / c.m + c.g
        pdot = (mx + c.iyz * q * r - q * hr - c.krx * p) / c.ix
        qdot = (my + c.izx * p * r + p * hr - c.kry * q) / c.iy
        rdot = (mz + c.ixy * p * q - c.krz * r) / c.iz
        t = q * sphi + r * cphi
        return (ax, ay, az, p + t * sth / cth, q * cphi - r * sphi, t / cth, pdot, qdot, rdot)

    def _motors(self, w: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """Omega_i^2 rows -> (u1, l u2, l u3, u4, Ir Omega_r)."""
        c = self._c
        w1, w2, w3, w4 = w
        u1 = c.kf * (w1 + w2 + w3 + w4)
        u2, u3 = c.kf * (w4 - w2), c.kf * (w1 - w3)
        u4 = c.km * (w1 - w2 + w3 - w4)
        omega_r = -np.sqrt(w1) + np.sqrt(w2) - np.sqrt(w3) + np.sqrt(w4)
        return (u1, c.l * u2, c.l * u3, u4, c.ir * omega_r)

    def _saturate(self, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """(n, 4) commanded u -> clipped Omega_i^2 rows (same formulas as the plant)."""
        c = self._c
        u1, u2, u3, u4 = u[:, 0], u[:, 1], u[:, 2], u[:, 3]
        a = u1 / c.kf
        b = u4 / c.km
        s13, s24 = 0.5 * (a + b), 0.5 * (a - b)
        d13, d42 = u3 / c.kf, u2 / c.kf
        w = (0.5 * (s13 + d13), 0.5 * (s24 - d42), 0.5 * (s13 - d13), 0.5 * (s24 + d42))
        return tuple(np.minimum(np.maximum(wi, 0.0), c.w_max) for wi in w)

    def _rk4(self, s: list[np.ndarray], h: float, da: tuple[Any, ...], db: tuple[Any, ...],
             dc: tuple[Any, ...]) -> list[np.ndarray]:
        x, y, z, vx, vy, vz, phi, th, psi, p, q, r = s
        hh = 0.5 * h
        f = self._derivative
        a = f(vx, vy, vz, phi, th, psi, p, q, r, da)
        vx1, vy1, vz1 = vx + hh * a[0], vy + hh * a[1], vz + hh * a[2]
        b = f(vx1, vy1, vz1, phi + hh * a[3], th + hh * a[4], psi + hh * a[5],
              p + hh * a[6], q + hh * a[7], r + hh * a[8], db)
        vx2, vy2, vz2 = vx + hh * b[0], vy + hh * b[1], vz + hh * b[2]
        cc = f(vx2, vy2, vz2, phi + hh * b[3], th + hh * b[4], psi + hh * b[5],
               p + hh * b[6], q + hh * b[7], r + hh * b[8], db)
        vx3, vy3, vz3 = vx + h * cc[0], vy + h * cc[1], vz + h * cc[2]
        d = f(vx3, vy3, vz3, phi + h * cc[3], th + h * cc[4], psi + h * cc[5],
              p + h * cc[6], q + h * cc[7], r + h * cc[8], dc)
        h6 = h / 6.0
        out = [x + h6 * (vx + 2.0 * (vx1 + vx2) + vx3),
               y + h6 * (vy + 2.0 * (vy1 + vy2) + vy3),
               z + h6 * (vz + 2.0 * (vz1 + vz2) + vz3)]
        out += [si + h6 * (ai + 2.0 * (bi + ci) + di)
                for si, ai, bi, ci, di in zip(s[3:], a, b, cc, d)]
        return out

    # ------------------------------------------------------------------ stepping
    def _array(self, name: str, value: Any, width: int) -> np.ndarray:
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be a numeric array, got {type(value).__name__}"
                              ) from None
        if a.shape == (width,):
            a = np.broadcast_to(a, (self._n, width))
        if a.shape != (self._n, width):
            raise ConfigError(f"{name} must have shape ({self._n}, {width}) or ({width},), "
                              f"got {a.shape}")
        return a

    def step(self, X: np.ndarray, U: np.ndarray, dt: float, force: np.ndarray | None = None,
             torque: np.ndarray | None = None) -> np.ndarray:
        """Integrate all vehicles from ``self.t`` to ``self.t + dt`` holding U (ZOH).

        Parameters
        ----------
        X : array_like, shape (n, 12)
            States (NED/FRD, SI units).
        U : array_like, shape (n, 4) or (4,)
            Commanded inputs (before saturation), held over dt.
        dt : float
            Duration [s], a positive multiple of ``dt_internal``.
        force : array_like, shape (n, 3) or (3,), optional
            External force in world NED [N], held over dt.
        torque : array_like, shape (n, 3) or (3,), optional
            External torque in body FRD [N m], held over dt.

        Returns
        -------
        ndarray, shape (n, 12)
            New states (roll and yaw wrapped to (-pi, pi]).

        Raises
        ------
        ConfigError
            Wrong shapes, non-finite U/force/torque or a bad dt.
        ModelValidityError
            (``on_invalid="raise"``) a vehicle's state is or becomes non-finite, or
            |theta| >= pi/2 - 1e-6; nothing is changed.
        """
        X = self._array("X", X, NX)
        U = self._array("U", U, NU)
        if not np.isfinite(U).all():
            raise ConfigError(f"U must be finite; non-finite rows "
                              f"{np.flatnonzero(~np.isfinite(U).all(axis=1)).tolist()}")
        wrench = []
        for name, value in (("force", force), ("torque", torque)):
            a = np.zeros((self._n, 3)) if value is None else self._array(name, value, 3)
            if not np.isfinite(a).all():
                raise ConfigError(f"{name} must be finite")
            wrench.append(a)
        n_sub = check_dt(dt, self._h)
        h = self._h

        valid = self._valid.copy()
        bad = ~(np.isfinite(X).all(axis=1) & (np.abs(X[:, THETA]) < THETA_LIMIT))
        if bad.any():
            self._invalid("at entry", bad, X, valid)
        s = [np.ascontiguousarray(X[:, i]) for i in range(NX)]
        s[PHI], s[PSI] = wrap_angles(s[PHI]), wrap_angles(s[PSI])

        wr = [np.ascontiguousarray(a[:, i]) for a in wrench for i in range(3)]
        w_target = self._saturate(U)
        lag_w = self._lag_w
        if self._lag:
            if lag_w is None:
                lag_w = w_target
            else:
                # Motors without lag (tau = 0) follow the new command from the first stage on.
                lag_w = tuple(np.where(self._has_lag, w0, wt) for w0, wt in zip(lag_w, w_target))
        else:
            mo = self._motors(w_target)
            d_const = (mo[0], wr[0], wr[1], wr[2], mo[1] + wr[3], mo[2] + wr[4], mo[3] + wr[5],
                       mo[4])

        def drive(mo: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
            return (mo[0], wr[0], wr[1], wr[2], mo[1] + wr[3], mo[2] + wr[4], mo[3] + wr[5],
                    mo[4])

        with np.errstate(all="ignore"):   # frozen/invalid rows may overflow; they are masked
            mo_c = None
            for k in range(n_sub):
                if self._lag:
                    w_a = lag_w
                    w_b = tuple(wt + (w0 - wt) * self._e_half for w0, wt in zip(w_a, w_target))
                    lag_w = tuple(wt + (w0 - wt) * self._e_full for w0, wt in zip(w_a, w_target))
                    mo_a = mo_c if mo_c is not None else self._motors(w_a)
                    mo_c = self._motors(lag_w)
                    da, db, dc = drive(mo_a), drive(self._motors(w_b)), drive(mo_c)
                else:
                    da = db = dc = d_const
                new = self._rk4(s, h, da, db, dc)
                phi, psi = new[PHI], new[PSI]
                new[PHI] = np.where(phi > _PI, phi - _TWO_PI,
                                    np.where(phi <= -_PI, phi + _TWO_PI, phi))
                new[PSI] = np.where(psi > _PI, psi - _TWO_PI,
                                    np.where(psi <= -_PI, psi + _TWO_PI, psi))
                total = sum(new)   # NaN/inf in any component shows up here
                bad = valid & ~(np.isfinite(total) & (np.abs(new[THETA]) < THETA_LIMIT))
                if bad.any():
                    self._invalid(f"at t = {self._t0 + (self._k + k + 1) * h!r} s", bad,
                                  np.stack(new, axis=1), valid)
                if not valid.all():
                    frozen = ~valid
                    new = [np.where(frozen, old, nw) for old, nw in zip(s, new)]
                s = new

        self._k += n_sub
        self._valid = valid
        if self._lag:
            self._lag_w = lag_w
        self._last_w = lag_w if self._lag else w_target
        return np.stack(s, axis=1)

    def _invalid(self, when: str, bad: np.ndarray, X: np.ndarray, valid: np.ndarray) -> None:
        idx = np.flatnonzero(bad)
        if self._on_invalid == "raise":
            raise ModelValidityError(
                f"{idx.size} vehicle(s) {idx[:10].tolist()} left the model's validity region "
                f"{when} (non-finite state or |theta| >= pi/2 - {THETA_MARGIN}); first: "
                f"{X[idx[0]].tolist()}")
        valid &= ~bad


__all__ = ["BatchPlant", "wrap_angles"]
