"""ROS-free closed loop: the same core objects as the nodes, in one process.

Sequence per control step k (identical to the lockstep ROS graph):

1. t_k = k Ts; the sensor measures y_k = sensor.measure(x, t_k) (sim_node);
2. the pipeline estimates and solves: u_k = pipeline.step(t_k, y_k, reference) (mpc_node);
3. the plant integrates Ts holding u_k, in output_dt chunks, recording the state on the output
   grid (sim_node publishing /quad/state);
and the run ends at n_steps * Ts. Times are integer nanoseconds, as on the ROS graph.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from quad_mpc.mpc import MpcStatus
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.rundata import ReferenceRevision, RunData, RunSource, StatusLog
from quad_mpc.scenario import Scenario
from quad_sim.errors import ModelValidityError

NS = 1_000_000_000


#: Former name of the result type, still imported by callers.
RunResult = RunData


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
    plant = scenario.build_plant()
    sensor = scenario.build_sensor()
    reference = scenario.build_reference()
    ts_ns = int(round(cfg.Ts * NS))
    out_ns = int(round(scenario.output_dt * NS))
    chunks = ts_ns // out_ns
    x = np.array(scenario.initial_state, dtype=float)
    t_ns = 0
    times, states = [0], [x.copy()]
    control_t, controls, statuses, solve_times, fallbacks = [], [], [], [], []
    error = ""
    start = time.perf_counter()
    for _ in range(scenario.n_steps):
        y = sensor.measure(x, t_ns * 1e-9)
        out = pipeline.step(t_ns * 1e-9, y, reference)
        res = out.result
        control_t.append(t_ns * 1e-9)
        controls.append(res.u)
        statuses.append(res.status)
        solve_times.append(res.solve_time)
        fallbacks.append(res.fallback)
        try:
            for _ in range(chunks):
                x = plant.step(x, res.u, out_ns * 1e-9)
                t_ns += out_ns
                times.append(t_ns)
                states.append(x.copy())
        except ModelValidityError as exc:
            error = str(exc)
            break
    return _run_data(scenario, times, states, control_t, controls, statuses, solve_times,
                     fallbacks, reference, time.perf_counter() - start, error)
