"""The lockstep step protocol: plant and sensor on the control and output grids.

One object for both paths that fly a run, so the rule that makes them bit-identical exists once:
``sim_node`` (over ROS) and :func:`quad_mpc.closed_loop.run` (in process) each hold a
:class:`Simulator` and only differ in how the measurement travels to the controller.

The protocol, with integer nanosecond times:

1. At a control instant t_k the sensor measures y_k = sensor.measure(x, t_k * 1e-9).
2. The controller answers with u_k (outside this object).
3. :meth:`Simulator.advance` integrates output periods holding u_k, recording the state on the
   output grid, and stops at the next control instant t_{k+1} with its measurement, unless the
   run is over (t_{k+1} >= duration: no measurement) or the vehicle left the model's validity
   (the grid points integrated so far and the error).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.plant import Plant
from quad_sim.sensor import Sensor


@dataclass(frozen=True)
class GridPoint:
    """One state on the output grid.

    Attributes
    ----------
    t_ns : int
        Simulated time [ns].
    x : ndarray, shape (12,)
        State (NED/FRD, SI).
    rotor_speeds : ndarray, shape (4,)
        Rotor speeds during the last integration step [rad/s].
    """

    t_ns: int
    x: np.ndarray
    rotor_speeds: np.ndarray


@dataclass(frozen=True)
class Measurement:
    """The sensor output at a control instant: stamp [ns] and values, shape (len(indices),)."""

    t_ns: int
    y: np.ndarray


@dataclass
class Advance:
    """What one :meth:`Simulator.advance` produced.

    Attributes
    ----------
    points : list of GridPoint
        The output-grid states integrated, in time order.
    measurement : Measurement or None
        The measurement at the control instant reached; None when the run ended or failed, or
        when the advance stopped between control instants (``max_periods``).
    done : bool
        The run reached its duration on this advance.
    error : str
        Non-empty when the vehicle left the model's validity (``points`` hold what came before).
    """

    points: list[GridPoint] = field(default_factory=list)
    measurement: Measurement | None = None
    done: bool = False
    error: str = ""


class Simulator:
    """Plant and sensor stepped on integer-nanosecond control and output grids.

    Parameters
    ----------
    plant : Plant
        The nonlinear plant (``plant.step(x, u, dt)``).
    sensor : Sensor
        The sensor (``sensor.measure(x, t)``).
    x0 : array_like, shape (12,)
        Initial state at t = 0.
    control_period_ns : int
        Control period Ts [ns]; the measurement instants are its multiples.
    output_period_ns : int
        State output grid [ns]; must divide ``control_period_ns``.
    duration_ns : int, optional
        Run length [ns]; 0 = unbounded. A run ends on the first control instant at or after it.

    Raises
    ------
    ConfigError
        Non-positive periods, an output period that does not divide the control period, or an
        initial state of the wrong size.
    """

    def __init__(self, plant: Plant, sensor: Sensor, x0, control_period_ns: int,
                 output_period_ns: int, duration_ns: int = 0) -> None:
        if control_period_ns <= 0 or output_period_ns <= 0:
            raise ConfigError(f"control and output periods must be > 0 ns, got "
                              f"{control_period_ns} and {output_period_ns}")
        if control_period_ns % output_period_ns:
            raise ConfigError(f"output period ({output_period_ns * 1e-9} s) must divide the "
                              f"control period ({control_period_ns * 1e-9} s)")
        if duration_ns < 0:
            raise ConfigError(f"duration must be >= 0 ns (0 = unbounded), got {duration_ns}")
        x = np.array(x0, dtype=float)
        if x.shape != (12,):
            raise ConfigError(f"initial state needs 12 values, got shape {x.shape}")
        self.plant, self.sensor = plant, sensor
        self.ts_ns, self.out_ns, self.duration_ns = control_period_ns, output_period_ns, duration_ns
        self.x = x
        self.t_ns = 0

    @property
    def periods_per_step(self) -> int:
        """Output periods in one control period."""
        return self.ts_ns // self.out_ns

    def current(self) -> GridPoint:
        """The present state as a grid point (the t = 0 point before any advance)."""
        return GridPoint(self.t_ns, self.x, self.plant.last_rotor_speeds)

    def measure(self) -> Measurement:
        """The sensor output at the present time (a control instant)."""
        return Measurement(self.t_ns, self.sensor.measure(self.x, self.t_ns * 1e-9))

    def advance(self, u: np.ndarray, max_periods: int | None = None) -> Advance:
        """Integrate holding ``u`` up to the next control instant.

        Parameters
        ----------
        u : ndarray, shape (4,)
            Input held over the advance (u1 [N], u2..u4 [N m]).
        max_periods : int, optional
            Stop after this many output periods even between control instants (a real-time
            simulator advances one output period per timer tick). Default: to the next control
            instant.

        Returns
        -------
        Advance
        """
        out = Advance()
        dt = self.out_ns * 1e-9
        limit = self.periods_per_step if max_periods is None else max_periods
        for _ in range(limit):
            try:
                self.x = self.plant.step(self.x, u, dt)
            except ModelValidityError as exc:
                out.error = str(exc)
                return out
            self.t_ns += self.out_ns
            out.points.append(GridPoint(self.t_ns, self.x,
                                        np.array(self.plant.last_rotor_speeds)))
            if self.t_ns % self.ts_ns:
                continue
            out.done = bool(self.duration_ns) and self.t_ns >= self.duration_ns
            if not out.done:
                out.measurement = self.measure()
            return out
        return out
