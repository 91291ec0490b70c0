"""ROS-free closed loop: the same core objects as the nodes, in one process.

The plant and sensor are stepped by :class:`quad_sim.simulator.Simulator`, the object
``sim_node`` holds, and the controller is the guarded controller plugin
(:class:`~quad_mpc.controllers.GuardedController`, ``controller`` of the scenario) that
``mpc_node`` holds. Per control step k: the simulator measures y_k at t_k = k Ts, the
controller answers u_k = controller.update(t_k, y_k, reference), and the simulator integrates
Ts holding u_k on the output grid, up to t_{k+1}; the run ends at n_steps * Ts. Times are
integer nanoseconds, as on the ROS graph, so both paths give the same numbers bit for bit. The
two sides talk the lockstep protocol (:mod:`quad_mpc.lockstep`) as the nodes do, through
function calls: the handshake, the run token and the numbering of every measurement and command.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from quad_mpc.lockstep import ControllerSide, SimulatorSide
from quad_mpc.mpc import MpcStatus
from quad_mpc.controllers.guard import GuardedController
from quad_mpc.rundata import ReferenceRevision, RunData, RunSource, StatusLog
from quad_mpc.scenario import Scenario
from quad_mpc.stamps import draw_token
from quad_sim.simulator import Simulator

NS = 1_000_000_000


def _run_data(scenario: Scenario, times: list[int], states: list[np.ndarray],
              control_t: list[float], controls: list[np.ndarray], statuses: list[MpcStatus],
              solve_times: list[float], fallbacks: list[bool], reference: Any,
              wall_time: float, error: str, step_times: list[float]) -> RunData:
    """The recorded lists of :func:`run` as a RunData (reference effective from t = 0)."""
    lower, upper = scenario.vehicle.input_bounds()
    status = StatusLog(t=np.array(control_t), solver_status=[s.name.lower() for s in statuses],
                       solve_time=np.array(solve_times, dtype=float),
                       fallback=np.array(fallbacks, dtype=bool),
                       step_time=np.array(step_times, dtype=float))
    return RunData(t_ns=np.array(times, dtype=np.int64), states=np.array(states),
                   control_t=np.array(control_t), controls=np.array(controls), status=status,
                   references=[ReferenceRevision(0, 0, 0, 0, str(getattr(reference, "name", "")),
                                                  reference)],
                   vehicle=scenario.vehicle, lower=np.asarray(lower, float),
                   upper=np.asarray(upper, float), bounds_source="vehicle",
                   error=error, wall_time=wall_time,
                   source=RunSource(library="quad_mpc.closed_loop"),
                   reference_messages=1, control_messages=len(controls), scenario=scenario)


class ProtocolLink:
    """The two sides of the lockstep protocol joined by function calls (no transport): the
    handshake at construction, then :meth:`exchange` per control instant.

    Example
    -------
    >>> link = ProtocolLink(0.02, 0.01, {"mass": 1.0})
    >>> link.exchange(0), link.exchange(20_000_000)
    (True, True)
    """

    def __init__(self, control_period: float, output_period: float, vehicle: dict) -> None:
        self.sim = SimulatorSide(control_period, output_period, draw_token(), vehicle=vehicle)
        self.controller = ControllerSide(control_period, vehicle)
        decision = self.controller.on_announcement(self.sim.announcement().to_json())
        confirmation = self.controller.confirmation("closed_loop", True, 0)
        if confirmation is None:
            raise RuntimeError(f"the controller side refused the run: {decision.message}")
        self.sim.on_confirmation(confirmation.to_json())
        self.sim.start()

    def exchange(self, t_ns: int) -> bool:
        """The measurement of ``t_ns`` out, its command back: True if the simulator side
        applies it (always, unless a rule is broken)."""
        sequence = self.sim.measurement_sent(t_ns, 0.0)
        if self.controller.screen_input(self.sim.run_token, t_ns, sequence).kind != "take":
            return False
        token, number = self.controller.next_command(t_ns)
        if self.sim.screen_control(token, t_ns, number, "base_frd").kind != "take":
            return False
        return self.sim.accept_control(t_ns, 0.0, t_ns, number).kind == "apply"


def run(scenario: Scenario) -> RunData:
    """Fly ``scenario`` in process; returns the recorded arrays (evaluate them with
    :func:`quad_mpc.analysis.evaluate`, as a bag of the same scenario)."""
    cfg = scenario.mpc_config()
    controller = GuardedController(scenario.build_controller(deterministic=True))
    reference = scenario.build_reference()
    sim = Simulator(scenario.build_plant(), scenario.build_sensor(), scenario.initial_state,
                    int(round(cfg.Ts * NS)), int(round(scenario.output_dt * NS)),
                    duration_ns=scenario.n_steps * int(round(cfg.Ts * NS)))
    link = ProtocolLink(cfg.Ts, scenario.output_dt, scenario.vehicle.to_dict())
    first = sim.current()
    times, states = [first.t_ns], [first.x.copy()]
    control_t, controls, statuses, solve_times, fallbacks = [], [], [], [], []
    step_times = []
    error = ""
    start = time.perf_counter()
    measurement = sim.measure()
    while measurement is not None:
        t = measurement.t_ns * 1e-9
        started = time.perf_counter()
        res = controller.update(t, measurement.y, reference).result
        step_times.append(time.perf_counter() - started)
        if not link.exchange(measurement.t_ns):
            raise RuntimeError(f"lockstep protocol broken at t={t} s")
        control_t.append(t)
        controls.append(res.u)
        statuses.append(res.status)
        solve_times.append(res.solve_time)
        fallbacks.append(res.fallback)
        step = sim.advance(res.u)
        times.extend(p.t_ns for p in step.points)
        states.extend(p.x.copy() for p in step.points)
        error, measurement = step.error, step.measurement
    return _run_data(scenario, times, states, control_t, controls, statuses, solve_times,
                     fallbacks, reference, time.perf_counter() - start, error, step_times)
