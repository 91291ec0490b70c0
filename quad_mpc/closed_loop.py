"""ROS-free closed loop: the same core objects as the nodes, in one process.

The plant and sensor are stepped by :class:`quad_sim.simulator.Simulator`, the object
``sim_node`` holds, and the controller is the :class:`~quad_mpc.pipeline.ControlPipeline` that
``mpc_node`` holds. Per control step k: the simulator measures y_k at t_k = k Ts, the pipeline
answers u_k = pipeline.step(t_k, y_k, reference), and the simulator integrates Ts holding u_k on the
output grid, up to t_{k+1}; the run ends at n_steps * Ts. Times are integer nanoseconds, as on the
ROS graph, so both paths give the same numbers bit for bit.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from quad_mpc.mpc import MpcStatus
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.rundata import ReferenceRevision, RunData, RunSource, StatusLog
from quad_mpc.scenario import Scenario
from quad_sim.simulator import Simulator

NS = 1_000_000_000


def _run_data(scenario: Scenario, times: list[int], states: list[np.ndarray],
              control_t: list[float], controls: list[np.ndarray], statuses: list[MpcStatus],
              solve_times: list[float], fallbacks: list[bool], reference: Any,
              wall_time: float, error: str) -> RunData:
    """The recorded lists of :func:`run` as a RunData (reference effective from t = 0)."""
    lower, upper = scenario.vehicle.input_bounds()
    status = StatusLog(t=np.array(control_t), solver_status=[s.name.lower() for s in statuses],
                       solve_time=np.array(solve_times, dtype=float),
                       fallback=np.array(fallbacks, dtype=bool))
    return RunData(t_ns=np.array(times, dtype=np.int64), states=np.array(states),
                   control_t=np.array(control_t), controls=np.array(controls), status=status,
                   references=[ReferenceRevision(0, 0, 0, 0, str(getattr(reference, "name", "")),
                                                  reference)],
                   vehicle=scenario.vehicle, lower=np.asarray(lower, float),
                   upper=np.asarray(upper, float), bounds_source="vehicle",
                   error=error, wall_time=wall_time,
                   source=RunSource(library="quad_mpc.closed_loop"),
                   reference_messages=1, control_messages=len(controls), scenario=scenario)


def run(scenario: Scenario) -> RunData:
    """Fly ``scenario`` in process; returns the recorded arrays (evaluate them with
    :func:`quad_mpc.analysis.evaluate`, as a bag of the same scenario)."""
    cfg = scenario.mpc_config()
    pipeline = ControlPipeline(scenario.vehicle, cfg, scenario.estimator_config(),
                               scenario.sensor_indices, deterministic=True)
    reference = scenario.build_reference()
    sim = Simulator(scenario.build_plant(), scenario.build_sensor(), scenario.initial_state,
                    int(round(cfg.Ts * NS)), int(round(scenario.output_dt * NS)),
                    duration_ns=scenario.n_steps * int(round(cfg.Ts * NS)))
    first = sim.current()
    times, states = [first.t_ns], [first.x.copy()]
    control_t, controls, statuses, solve_times, fallbacks = [], [], [], [], []
    error = ""
    start = time.perf_counter()
    measurement = sim.measure()
    while measurement is not None:
        t = measurement.t_ns * 1e-9
        res = pipeline.step(t, measurement.y, reference).result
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
                     fallbacks, reference, time.perf_counter() - start, error)
