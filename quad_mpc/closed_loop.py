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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quad_mpc.pipeline import ControlPipeline
from quad_mpc.scenario import Scenario
from quad_sim.errors import ModelValidityError

NS = 1_000_000_000


@dataclass
class RunResult:
    """Arrays of one in-process run (NED, SI)."""

    scenario: Scenario
    t: np.ndarray                 # (n,) state times [s]
    states: np.ndarray            # (n, 12)
    control_t: np.ndarray         # (K,) control instants [s]
    controls: np.ndarray          # (K, 4)
    statuses: list = field(default_factory=list)       # MpcStatus per step
    solve_times: list = field(default_factory=list)
    fallbacks: list = field(default_factory=list)
    reference: Any = None         # SampledTrajectory used (as on the wire)
    wall_time: float = 0.0
    error: str = ""               # non-empty if the vehicle left the model's validity

    def reference_positions(self) -> np.ndarray:
        """The reference at each state time (n, 3), sampled as the analysis does."""
        return self.reference.sample_many(self.t).position


def run(scenario: Scenario) -> RunResult:
    """Fly ``scenario`` in process; returns the recorded arrays."""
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
    return RunResult(scenario=scenario, t=np.array(times, dtype=np.int64) * 1e-9,
                     states=np.array(states), control_t=np.array(control_t),
                     controls=np.array(controls), statuses=statuses, solve_times=solve_times,
                     fallbacks=fallbacks, reference=reference,
                     wall_time=time.perf_counter() - start, error=error)
