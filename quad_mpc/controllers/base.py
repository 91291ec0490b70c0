"""The controller interface: what ``mpc_node`` and the in-process loop fly.

A controller is built from the nominal vehicle, the control period and its own validated
settings (a :class:`~quad_sim.config.base.Schema` subclass, ``Settings``), and is stepped once
per measurement with ``controller.update(t, y, reference)``. It estimates the state itself (the
measurement holds only the measured indices), so a controller and its estimator come as one.

Two ways to write one:

* subclass :class:`StateFeedbackController` and implement ``control(t, x_hat, d_hat,
  reference) -> u``: the project's Kalman filter (``estimator.*``) supplies the estimate and
  the measurement checks, the command is checked and clipped to the input bounds;
* subclass :class:`Controller` and implement ``update`` and ``reset`` yourself.

Controllers are found by name through the entry-point group ``quad_mpc.controllers``
(:mod:`quad_mpc.controllers.registry`); a guide is in ``docs/guides/controllers.md``.
"""

from __future__ import annotations

import abc
import math
import time
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from quad_sim.config.base import Schema, validate
from quad_mpc.estimator import EstimatorConfig
from quad_mpc.mpc import MpcConfig, MpcResult, MpcStatus
from quad_mpc.pipeline import ControlPipeline, StepOutput
from quad_sim.errors import ConfigError, QuadError
from quad_sim.params import VehicleParams
from quad_sim.state import NU, NX

#: The measured state indices of the default sensor (x, y, z, phi, theta, psi).
DEFAULT_MEASURED = (0, 1, 2, 6, 7, 8)


class CommandError(QuadError, ValueError):
    """A controller returned a command that must not be applied (NaN, wrong shape)."""


class NoSettings(Schema):
    """Settings of a controller that has none."""


class Controller(abc.ABC):
    """Base class of every controller plugin.

    Parameters
    ----------
    vehicle : VehicleParams
        The controller's nominal model of the vehicle (SI units).
    Ts : float
        Control period [s]; :meth:`update` is called at t_k = k Ts.
    settings : Settings instance or mapping, optional
        The controller's own settings; a mapping (or None: all defaults) is validated with
        :attr:`Settings`, and a problem is one :class:`ConfigError` line.
    measured : sequence of int
        State indices in each measurement ``y`` (quad_sim.state order).
    estimator : EstimatorConfig, optional
        The Kalman filter's settings (``estimator.*``), for controllers that use it.
    estimator_mode : {"kalman", "passthrough"}
        ``passthrough``: ``y`` is the full true state (a comparison baseline).
    deterministic : bool
        Lockstep and in-process runs: the result must not depend on wall-clock time.

    Attributes
    ----------
    Settings : type of Schema
        Class attribute: the pydantic schema of the settings (fields made with
        :func:`quad_sim.config.base.quantity` carry descriptions, units and ranges, which
        become the ROS parameters ``<name>.<field>`` of ``mpc_node`` and its ``--help``).
    settings : Settings
        The validated settings.
    """

    Settings: ClassVar[type[Schema]] = NoSettings

    def __init__(self, vehicle: VehicleParams, Ts: float, settings: Any = None, *,
                 measured: Sequence[int] = DEFAULT_MEASURED,
                 estimator: EstimatorConfig | None = None, estimator_mode: str = "kalman",
                 deterministic: bool = False) -> None:
        if not isinstance(vehicle, VehicleParams):
            raise ConfigError(f"vehicle must be a VehicleParams, got {type(vehicle).__name__}")
        if not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and Ts > 0):
            raise ConfigError(f"Ts must be a positive number of seconds, got {Ts!r}")
        self.vehicle, self.Ts = vehicle, float(Ts)
        self.settings = (settings if isinstance(settings, self.Settings)
                         else validate(self.Settings, settings, type(self).__name__))
        self.measured = tuple(int(i) for i in measured)
        self.estimator_config = estimator if estimator is not None else EstimatorConfig()
        self.estimator_mode = estimator_mode
        self.deterministic = deterministic
        self.lower, self.upper = vehicle.input_bounds()

    @abc.abstractmethod
    def update(self, t: float, y: Sequence[float], reference: Any) -> StepOutput:
        """One control step.

        Parameters
        ----------
        t : float
            Time of the measurement, the control instant t_k [s].
        y : array_like, shape (len(measured),)
            Measured state components (SI, NED/FRD).
        reference : object with ``sample_many(times) -> TrajectorySamples``, or None
            The reference trajectory (absolute times [s]); None: hold the current position.

        Returns
        -------
        StepOutput
            ``result.u`` (4,) is the command [N, N, N, N m]; ``result`` also carries the
            status fields published on ``/quad/mpc/status``.

        Raises
        ------
        ConfigError
            The measurement or reference is refused (the controller is left unchanged; the
            node answers with the safe command). Anything else a controller raises is a fault:
            counted, logged and replaced by the safe command (:class:`GuardedController`).
        """

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the estimate and any internal state (the next measurement starts over)."""

    def applied(self, u: Sequence[float]) -> None:
        """Tell the controller that ``u`` (4,) was applied instead of its own command."""

    @property
    def disturbance_model(self) -> str:
        """How the disturbance estimate of the status enters the model ("none" if none)."""
        return "none"


class PipelineController(Controller):
    """A controller whose estimation and measurement checks are a :class:`ControlPipeline`
    (the object ``mpc_node`` held before controllers were plugins).

    Subclasses set ``self.pipeline`` in ``__init__`` (see :meth:`_pipeline`).
    """

    pipeline: ControlPipeline

    def _pipeline(self, mpc: MpcConfig, law: Any = None) -> ControlPipeline:
        return ControlPipeline(self.vehicle, mpc, self.estimator_config,
                               tuple(range(NX)) if self.estimator_mode == "passthrough"
                               else self.measured, self.estimator_mode,
                               deterministic=self.deterministic, law=law)

    def update(self, t: float, y: Sequence[float], reference: Any) -> StepOutput:
        return self.pipeline.step(t, y, reference)

    def reset(self) -> None:
        self.pipeline.reset()

    def applied(self, u: Sequence[float]) -> None:
        self.pipeline.applied(u)

    @property
    def disturbance_model(self) -> str:
        return self.pipeline.disturbance_model


class StateFeedbackController(PipelineController):
    """A controller that maps the state estimate to a command: implement :meth:`control`.

    The estimate is the project's Kalman filter on the hover model (``estimator.*``; with
    ``estimator_mode: passthrough`` the true state), started from the first measurement. The
    command is checked (shape (4,), finite: else :class:`CommandError`, a fault) and clipped to
    ``vehicle.input_bounds()``; the status reports ``ok`` (``no_reference`` without a
    reference) and the time :meth:`control` took as ``solve_time``.
    """

    def __init__(self, vehicle: VehicleParams, Ts: float, settings: Any = None,
                 **context: Any) -> None:
        super().__init__(vehicle, Ts, settings, **context)
        # The pipeline needs an MpcConfig only for Ts (the hover model of the estimator).
        mpc = MpcConfig(Ts=self.Ts, time_limit=min(0.5 * self.Ts, 0.01), N=1, M=1)
        self.pipeline = self._pipeline(mpc, law=_Law(self))
        self._hold: np.ndarray | None = None

    @abc.abstractmethod
    def control(self, t: float, x_hat: np.ndarray, d_hat: np.ndarray,
                reference: Any) -> np.ndarray:
        """The command for the estimate ``x_hat``.

        Parameters
        ----------
        t : float
            Control instant [s].
        x_hat : ndarray, shape (12,)
            State estimate (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r), SI, NED/FRD.
        d_hat : ndarray, shape (nd,)
            Disturbance estimate of the filter (``disturbance_model``; may be empty).
        reference : trajectory with ``sample_many`` or None
            :meth:`target` samples it (or holds the first position without one).

        Returns
        -------
        ndarray, shape (4,)
            u = (total thrust [N], roll force [N], pitch force [N], yaw torque [N m]) as in
            quad_sim.dynamics; clipped to the input bounds afterwards.
        """

    def reset_state(self) -> None:
        """Forget the law's own state (integrators, filters); called by :meth:`reset`."""

    def target(self, t: float, x_hat: np.ndarray, reference: Any) -> dict[str, Any]:
        """The reference at ``t``: position, velocity, acceleration (3,) [m, m/s, m/s^2],
        yaw [rad] and yaw_rate [rad/s]. Without a reference: hold the position and yaw of the
        first step without one, at rest."""
        if reference is None:
            if self._hold is None:
                self._hold = np.array(x_hat, dtype=float)
            zero = np.zeros(3)
            return {"position": self._hold[0:3].copy(), "velocity": zero,
                    "acceleration": zero, "yaw": float(self._hold[8]), "yaw_rate": 0.0}
        self._hold = None
        s = reference.sample_many(np.array([t]))
        return {"position": np.asarray(s.position[0], float),
                "velocity": np.asarray(s.velocity[0], float),
                "acceleration": np.asarray(s.acceleration[0], float),
                "yaw": float(s.yaw[0]), "yaw_rate": float(s.yaw_rate[0])}


class _Law:
    """Adapts :meth:`StateFeedbackController.control` to the pipeline's controller calls."""

    def __init__(self, owner: StateFeedbackController) -> None:
        self.owner = owner
        self._clip_tol = 1e-3 * (owner.upper - owner.lower)

    def set_deterministic(self, on: bool = True) -> None:
        """Nothing to do: a state-feedback law does not depend on wall-clock time."""

    def reset(self) -> None:
        self.owner._hold = None
        self.owner.reset_state()

    def update(self, t: float, x_hat: np.ndarray, reference: Any, disturbance: Any = None,
               disturbance_model: str = "none") -> MpcResult:
        start = time.perf_counter()
        d_hat = np.zeros(0) if disturbance is None else np.asarray(disturbance, float)
        u = self.owner.control(t, np.asarray(x_hat, float), d_hat, reference)
        elapsed = time.perf_counter() - start
        return command_result(u, x_hat, self.owner.lower, self.owner.upper, elapsed,
                              MpcStatus.NO_REFERENCE if reference is None else MpcStatus.OK,
                              self._clip_tol)


def checked_command(u: Any) -> np.ndarray:
    """``u`` as a finite float array (4,), or :class:`CommandError` saying what is wrong."""
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise CommandError(f"command must be {NU} numbers, got {type(u).__name__}") from None
    if arr.shape != (NU,):
        raise CommandError(f"command must have shape ({NU},), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise CommandError(f"command must be finite, got {arr.tolist()}")
    return arr


def command_result(u: Any, x_hat: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   solve_time: float, status: MpcStatus = MpcStatus.OK,
                   clip_tol: np.ndarray | float = 0.0) -> MpcResult:
    """The :class:`MpcResult` of a command ``u`` computed without a plan: checked
    (:func:`checked_command`), clipped to [lower, upper]; the "plan" is x_hat and u."""
    arr = checked_command(u)
    out = np.minimum(np.maximum(arr, lower), upper)
    change = np.abs(out - arr)
    return MpcResult(u=out, status=status, solver_status="ok", iterations=0,
                     solve_time=float(solve_time), cost=math.nan, fallback=False,
                     clipped=bool((change > clip_tol).any()),
                     predicted_states=np.array(x_hat, dtype=float)[None, :],
                     predicted_inputs=out[None, :], clip_amount=float(change.max()))


def settings_mapping(settings: Any) -> Mapping[str, Any]:
    """A settings instance or mapping as a plain mapping (for records and params files)."""
    if isinstance(settings, Schema):
        return settings.model_dump()
    return dict(settings or {})


__all__ = ["CommandError", "Controller", "DEFAULT_MEASURED", "NoSettings",
           "PipelineController", "StateFeedbackController", "checked_command",
           "command_result", "settings_mapping"]
