"""State estimation: the paper's "linear quadratic estimator" as a steady-state Kalman filter.

The filter runs on the discretized hover model (deviation coordinates) augmented with constant
disturbance states d, which is what makes the MPC offset-free:

    [dx; d][k+1] = [[Ad, Ed], [0, I]] [dx; d][k] + [Bd; 0] du[k] + noise
    dy[k]        = [C_meas, Cd] [dx; d][k] + noise

``Ed`` / ``Cd`` come from :func:`quad_mpc.linearization.disturbance_matrices` (models ``"none"``,
``"input"``, ``"acceleration"``; ``"output"`` is refused for this plant because it is not
detectable, see :class:`KalmanEstimator`). The gain is the steady-state (predictor-corrector)
Kalman gain ``L = P C^T (C P C^T + R)^-1`` with ``P`` the a-priori covariance from
:func:`scipy.linalg.solve_discrete_are`.

Verb: ``x_hat = estimator.update(u, y)`` where ``u`` is the input that was applied over the
interval that ended with the measurement ``y`` (predict with ``u``, then correct with ``y``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.linalg

from quad_sim.config.base import adopt, build, defaults, validate
from quad_mpc.config.estimator import EstimatorSchema
from quad_mpc.heading import HeadingFrame, check_measured, wrap_array, wrap_float
from quad_mpc.linearization import (LinearModel, disturbance_matrices,
                                    disturbance_size)
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.state import NU, NX, PSI, STATE_NAMES


#: A single ``disturbance_noise`` value v gives the lateral pair of ``"input_lateral"`` the
#: variance v * LATERAL_NOISE_RATIO (its input states v). Why: faster lateral estimation
#: absorbs the hover model's error in steep manoeuvres -- a 6 m step while turning 3 rad in yaw
#: (test/core/test_heading.py) diverges with 1e-2 or 1e-4 on the pair, settles with 3e-5.
LATERAL_NOISE_RATIO = 3e-3


def disturbance_noise(config: "EstimatorConfig", nd: int) -> np.ndarray:
    """The disturbance states' process-noise variances (nd,) of ``config``: its
    ``disturbance_noise`` broadcast (one value = all but the lateral pair of
    ``"input_lateral"``, which takes ``LATERAL_NOISE_RATIO`` of it)."""
    q = _broadcast("disturbance_noise", config.disturbance_noise, nd)
    if config.disturbance_model == "input_lateral" and len(config.disturbance_noise) == 1:
        q[NU:] *= LATERAL_NOISE_RATIO
    return q


def _broadcast(name: str, v: tuple[float, ...], size: int) -> np.ndarray:
    if len(v) == 1:
        return np.full(size, v[0])
    if len(v) != size:
        raise ConfigError(f"{name} has {len(v)} entries but the model needs 1 or {size}")
    return np.array(v)


# ---------------------------------------------------------------------------- config
_DEFAULTS = defaults(EstimatorSchema)


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :class:`KalmanEstimator` (validated; build from YAML with ``from_mapping``).

    Attributes
    ----------
    disturbance_model : {"input", "acceleration", "none", "output"}
        Constant disturbance states appended to the state (see module docstring).
        ``"output"`` is accepted here but refused by :class:`KalmanEstimator` for this plant
        (not detectable).
    process_noise : float or sequence of 12 float
        Diagonal of the per-step process-noise covariance Q on the 12 states, in squared state
        units (m^2, (m/s)^2, rad^2, (rad/s)^2). A single number is used for all states.
    disturbance_noise : float or sequence of nd float
        Diagonal of the per-step random-walk covariance on the disturbance states, in squared
        disturbance units (N^2 / (N m)^2 for ``"input"``, (m/s^2)^2 / (rad/s^2)^2 for
        ``"acceleration"``). Larger = faster disturbance estimation, more noise. One value:
        all states, except the lateral pair of ``"input_lateral"`` (:func:`disturbance_noise`).
    measurement_noise : float or sequence of ny float
        Diagonal of the measurement-noise covariance R, one per measured output (m^2, rad^2).
    yaw_frame_threshold : float
        [rad] The filter runs in a heading frame (quad_mpc.heading) re-centred on the estimated
        yaw whenever it is more than this away, so its hover model holds at any heading.
        0 = off: the model's one linearization yaw, as in the paper. The filter is the exact
        Kalman filter at the frame's heading when Q and R treat x and y (and vx, vy) alike,
        as the defaults do.
    """

    disturbance_model: str = _DEFAULTS["disturbance_model"]
    process_noise: Any = _DEFAULTS["process_noise"]
    disturbance_noise: Any = _DEFAULTS["disturbance_noise"]
    measurement_noise: Any = _DEFAULTS["measurement_noise"]
    yaw_frame_threshold: float = _DEFAULTS["yaw_frame_threshold"]

    def __post_init__(self) -> None:
        adopt(self, EstimatorSchema, "estimator")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> "EstimatorConfig":
        """Build from a dict (e.g. the YAML ``estimator:`` section); unknown keys are an error."""
        return build(cls, validate(EstimatorSchema, data, "estimator"))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists for tuples), suitable for YAML."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


# ---------------------------------------------------------------------------- checks
def _check_vector(name: str, value: Any, size: int) -> np.ndarray:
    if (type(value) is np.ndarray and value.shape == (size,) and value.dtype == np.float64
            and math.isfinite(value.sum())):
        return value                # fast path: already a finite float vector (not copied)
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):     # dict, string, ragged list, 10**400
        raise ConfigError(f"{name} must be {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise ConfigError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ConfigError(f"{name} must be finite, got {v}")
    return v


def undetectable_modes(a: np.ndarray, c: np.ndarray, tol: float = 1e-8
                       ) -> list[tuple[complex, np.ndarray]]:
    """PBH test: modes of (A, C) with ``|lambda| >= 1`` that the outputs cannot see.

    Returns
    -------
    list of (lambda, basis)
        For each marginal/unstable eigenvalue where ``rank [lambda I - A; C] < n``, an
        orthonormal basis (n, k) of the null space (the undetectable directions).
        Empty = detectable.
    """
    n = a.shape[0]
    bad: list[tuple[complex, np.ndarray]] = []
    seen: list[complex] = []
    for lam in np.linalg.eigvals(a):
        if abs(lam) < 1.0 - 1e-9:
            continue
        # Integrators give clusters of eigenvalues near 1; test each cluster once, at its value
        # rounded onto the unit circle's real point when it is numerically 1.
        if abs(lam - 1.0) < 1e-6:
            lam = 1.0 + 0.0j
        if any(abs(lam - s) < 1e-6 for s in seen):
            continue
        seen.append(lam)
        pbh = np.vstack([lam * np.eye(n) - a, c])
        _, s, vh = np.linalg.svd(pbh)
        rank = int(np.sum(s > tol * max(1.0, s[0])))
        if rank < n:
            bad.append((lam, vh[rank:].conj().T))
    return bad


# ---------------------------------------------------------------------------- estimators
class KalmanEstimator:
    """Steady-state Kalman filter on the hover model with constant-disturbance states.

    Parameters
    ----------
    model : LinearModel
        Discretized model; the filter runs at ``model.Ts`` on ``model.measured`` outputs.
    config : EstimatorConfig

    Attributes
    ----------
    x_hat : ndarray, shape (12,)
        Current a-posteriori state estimate (absolute, NED/FRD, SI).
    d_hat : ndarray, shape (nd,)
        Current disturbance estimate (units of the disturbance model; empty for ``"none"``).
    disturbance_model : str
    gain : ndarray, shape (12 + nd, ny)
        Steady-state Kalman gain L (read-only).
    covariance : ndarray, shape (12 + nd, 12 + nd)
        Steady-state a-priori error covariance P (the DARE solution, read-only).

    Raises
    ------
    ConfigError
        Noise sizes that do not match the model, or an undetectable augmented model (always the
        case for ``"output"`` here: at hover x, y, z and psi are pure integrators, so a constant
        offset of their measurements is indistinguishable from a constant position/yaw offset).
    """

    def __init__(self, model: LinearModel, config: EstimatorConfig | None = None) -> None:
        config = EstimatorConfig() if config is None else config
        if not isinstance(model, LinearModel):
            raise ConfigError(f"model must be a LinearModel, got {type(model).__name__}")
        self.model = model
        self.config = config
        self.disturbance_model = config.disturbance_model
        nd = disturbance_size(model, config.disturbance_model)
        ny = len(model.measured)
        ed, cd = disturbance_matrices(model, config.disturbance_model)
        n = NX + nd
        self._nd, self._ny = nd, ny
        a = np.eye(n)
        a[:NX, :NX] = model.Ad
        a[:NX, NX:] = ed
        b = np.zeros((n, NU))
        b[:NX] = model.Bd
        c = np.hstack([model.C_meas, cd])
        self._a, self._b, self._c = a, b, c

        bad = undetectable_modes(a, c)
        if bad:
            names = [STATE_NAMES[i] for i in range(NX)] + [f"d{i}" for i in range(nd)]
            parts = []
            for lam, vec in bad:
                weight = np.linalg.norm(vec, axis=1)
                big = [names[i] for i in np.flatnonzero(weight > 0.1 * weight.max())]
                parts.append(f"{vec.shape[1]} undetectable direction(s) at eigenvalue "
                             f"{lam.real:.6g}{lam.imag:+.3g}j involving {big}")
            why = ""
            if config.disturbance_model == "output":
                why = (" At hover the positions and the yaw are pure integrators (eigenvalue 1),"
                       " so a constant offset of their measurements cannot be told apart from a"
                       " constant offset of the states themselves.")
            raise ConfigError(
                f"disturbance model {config.disturbance_model!r} with measured outputs "
                f"{[STATE_NAMES[i] for i in model.measured]} is not detectable: "
                f"{'; '.join(parts)}.{why} Use 'input' or 'acceleration' (both detectable "
                "with the default measurements), or 'none'.")

        q = np.concatenate([_broadcast("process_noise", config.process_noise, NX),
                            disturbance_noise(config, nd)])
        r = _broadcast("measurement_noise", config.measurement_noise, ny)
        try:
            p = scipy.linalg.solve_discrete_are(a.T, c.T, np.diag(q), np.diag(r))
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ConfigError(f"Kalman DARE has no stabilizing solution: {exc}") from None
        s = c @ p @ c.T + np.diag(r)
        gain = np.linalg.solve(s, c @ p).T      # P C^T S^-1, S symmetric
        if not np.all(np.isfinite(gain)):
            raise ConfigError("Kalman gain is not finite; check the noise covariances")
        self.gain = gain
        self.covariance = p
        self.gain.setflags(write=False)
        self.covariance.setflags(write=False)
        self._y_op = model.C_meas @ model.x_op
        # Constants, read-only: a pipeline's snapshot then need not copy them.
        for arr in (self._a, self._b, self._c, self._y_op):
            arr.setflags(write=False)
        # Which measured output is the yaw: its innovation is wrapped to (-pi, pi].
        self._yaw_row = model.measured.index(PSI) if PSI in model.measured else None
        if config.yaw_frame_threshold > 0.0:
            why = check_measured(model.measured)
            if why:
                raise ConfigError(f"{why}; or set yaw_frame_threshold: 0")
        self._frame = HeadingFrame()   # z is in this frame (see quad_mpc.heading)
        self._z = np.zeros(n)

    # ------------------------------------------------------------------ state
    @property
    def augmented_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the augmented filter model, shapes (n, n), (n, 4), (ny, n), n = 12 + nd.

        Deviation coordinates: z = [x - x_op; d], input u - u_op, output y - C_meas x_op.
        """
        return self._a.copy(), self._b.copy(), self._c.copy()

    @property
    def x_hat(self) -> np.ndarray:
        """Current state estimate, shape (12,), world coordinates (a copy)."""
        return self._frame.states_out(self.model.x_op + self._z[:NX])

    @property
    def d_hat(self) -> np.ndarray:
        """Current disturbance estimate, shape (nd,), world coordinates (a copy)."""
        return self._frame.disturbance_out(self._z[NX:], self.disturbance_model)

    def reset(self, x0: Sequence[float], d0: Sequence[float] | None = None) -> None:
        """Set the estimate to ``x0`` (12,) and the disturbance to ``d0`` (nd,) or zero."""
        x0 = _check_vector("x0", x0, NX)
        d0 = np.zeros(self._nd) if d0 is None else _check_vector("d0", d0, self._nd)
        self._set(HeadingFrame(), x0, d0)

    def _set(self, frame: HeadingFrame, x: np.ndarray, d: np.ndarray) -> None:
        """Hold world estimate (x, d) in ``frame``, re-centred on x's yaw if needed."""
        frame = frame.followed(x[PSI] - self.model.x_op[PSI],
                               self.config.yaw_frame_threshold)
        z = np.concatenate([frame.states_in(x) - self.model.x_op,
                            frame.disturbance_in(d, self.disturbance_model)])
        z[PSI] = wrap_array(z[PSI])
        self._frame, self._z = frame, z

    def update(self, u: Sequence[float], y: Sequence[float]) -> np.ndarray:
        """One filter step: predict with the applied input, correct with the measurement.

        Parameters
        ----------
        u : array_like, shape (4,)
            Input applied over the interval that ended at ``y`` (N, N, N, N m).
        y : array_like, shape (ny,)
            Measured outputs ``x[model.measured]`` (m, rad).

        Returns
        -------
        ndarray, shape (12,)
            The new state estimate ``x_hat``.

        Raises
        ------
        ConfigError
            ``u`` or ``y`` has the wrong size or is not finite; the estimate is left unchanged.
        """
        u = _check_vector("u", u, NU)
        y = _check_vector("y", y, self._ny)
        if self.config.yaw_frame_threshold > 0.0:
            # x_hat's yaw alone, with x_hat's arithmetic (op + z, then + the frame's angle).
            yaw = self.model.x_op[PSI] + self._z[PSI]
            if not self._frame.identity:
                yaw = yaw + self._frame.angle
            frame = self._frame.followed(yaw - self.model.x_op[PSI],
                                         self.config.yaw_frame_threshold)
            if frame is not self._frame:
                self._set(frame, self.x_hat, self.d_hat)
            if not self._frame.identity:    # (y itself is not written to below)
                y = self._frame.measurement_in(y, self.model.measured)
        z_pred = self._a @ self._z + self._b @ (u - self.model.u_op)
        innovation = y - self._y_op - self._c @ z_pred
        if self._yaw_row is not None:
            innovation[self._yaw_row] = wrap_float(innovation[self._yaw_row])
        z_new = z_pred + self.gain @ innovation
        if not math.isfinite(z_new.sum()):
            raise ModelValidityError("Kalman update produced a non-finite estimate; "
                                     "estimate left unchanged")
        self._z = z_new
        return self.x_hat


class PassThroughEstimator:
    """For comparison: the full state is measured, so the "estimate" is the measurement.

    ``update(u, y)`` checks ``u`` (4,) and ``y`` (12,) and returns a copy of ``y``.
    There are no disturbance states (``disturbance_model == "none"``, ``d_hat`` empty).
    """

    disturbance_model = "none"

    def __init__(self, model: LinearModel | None = None) -> None:
        self.model = model
        self._x = np.zeros(NX) if model is None else np.array(model.x_op)

    @property
    def x_hat(self) -> np.ndarray:
        """Last measured state, shape (12,) (a copy)."""
        return self._x.copy()

    @property
    def d_hat(self) -> np.ndarray:
        """Always empty, shape (0,)."""
        return np.zeros(0)

    def reset(self, x0: Sequence[float], d0: Sequence[float] | None = None) -> None:
        """Set the estimate to ``x0`` (12,); ``d0`` must be None or empty."""
        x0 = _check_vector("x0", x0, NX)
        if d0 is not None and np.size(d0) != 0:
            raise ConfigError("PassThroughEstimator has no disturbance states; d0 must be None")
        self._x = np.array(x0)

    def update(self, u: Sequence[float], y: Sequence[float]) -> np.ndarray:
        """Return the measured full state ``y`` (12,) after checking ``u`` (4,) and ``y``."""
        _check_vector("u", u, NU)
        self._x = np.array(_check_vector("y (full state)", y, NX))
        return self._x.copy()


__all__ = ["LATERAL_NOISE_RATIO", "EstimatorConfig", "KalmanEstimator",
           "PassThroughEstimator", "disturbance_noise", "undetectable_modes"]
