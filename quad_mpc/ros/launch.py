"""Run a scenario through the ROS graph: the four nodes as separate processes, in lockstep.

Used by ``reproduce`` and by the end-to-end tests. The nodes are the installed executables
(``<prefix>/lib/quad_mpc/<exe>``, what ``ros2 run`` starts), configured with a generated ROS
params file derived from the :class:`~quad_mpc.scenario.Scenario`, so the ROS run and the
in-process run (:mod:`quad_mpc.closed_loop`) are built from the same values.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable


from quad_mpc.ros.dds import configure_dds
from quad_mpc.ros.process import NodeProcess
from quad_mpc.scenario import Scenario, _plain
from quad_sim.errors import QuadError

NODES = ("reference_node", "recorder_node", "mpc_node", "sim_node")


def node_models(scenario: Scenario, bag_dir: Path) -> dict[str, Any]:
    """The validated parameters (quad_mpc.config.nodes schemas) of every node for
    ``scenario``."""
    from quad_mpc.config.nodes import (MpcNodeParams, RecorderNodeParams, ReferenceNodeParams,
                                       SimNodeParams)
    from quad_mpc.trajectories import reference_duration

    cfg = scenario.mpc_config()
    vehicle = scenario.vehicle.to_dict()
    sim = SimNodeParams(
        mode="lockstep", control_period=cfg.Ts, output_period=scenario.output_dt,
        duration=scenario.n_steps * cfg.Ts, lockstep_timeout=10.0, on_timeout="stop",
        min_state_subscribers=1, min_measurement_subscribers=2, start_delay=1.0,
        seed=scenario.seed, vehicle=vehicle,
        plant={"mismatch": dict(scenario.mismatch), "dt_internal": scenario.dt_internal,
               "initial_state": scenario.initial_state,
               "input_disturbances": _plain(list(scenario.input_disturbances)),
               "external": _plain(list(scenario.external))},
        sensor={"indices": scenario.sensor_indices, "noise_std": scenario.sensor_noise_std})
    mpc = MpcNodeParams(mode="lockstep", measured_indices=scenario.sensor_indices,
                        wait_for_reference=True, vehicle=vehicle, mpc=cfg.to_dict(),
                        estimator=scenario.estimator_config().to_dict())
    ref = ReferenceNodeParams(
        trajectory=_plain(dict(scenario.trajectory)), sample_dt=scenario.reference_dt,
        duration=reference_duration(scenario.duration, cfg.N, cfg.Ts), start_time=0.0)
    return {"sim_node": sim, "mpc_node": mpc, "reference_node": ref,
            "recorder_node": RecorderNodeParams(output_dir=str(bag_dir), compression="zstd")}


def node_parameters(scenario: Scenario, bag_dir: Path) -> dict[str, dict]:
    """ROS parameters of every node for ``scenario`` (one ``ros__parameters`` dict each),
    flattened from :func:`node_models` by :func:`quad_mpc.config.params.parameters`."""
    from quad_mpc.config.params import parameters

    params = {name: parameters(model) for name, model in node_models(scenario,
                                                                      bag_dir).items()}
    rec = {"output_dir": str(bag_dir), "compression": "zstd"}
    lower, upper = scenario.vehicle.input_bounds()
    rec["run_config"] = json.dumps(_plain({
        "scenario": scenario.to_mapping(), "seed": scenario.seed,
        "vehicle": scenario.vehicle.to_dict(), "control_period": float(scenario.control_period),
        "input_bounds_lower": lower.tolist(), "input_bounds_upper": upper.tolist(),
        **{k: v for k, v in params.items() if k != "recorder_node"}}), default=_json_default)
    params["recorder_node"] = rec
    return params


def _json_default(value: Any) -> Any:
    return str(value)


@dataclass
class RosRun:
    """Outcome of one scenario through the ROS graph."""

    scenario: Scenario
    bag_dir: Path
    wall_time: float
    exit_codes: dict
    logs: Path

    @property
    def ok(self) -> bool:
        return all(code == 0 for code in self.exit_codes.values())


def run_ros(scenario: Scenario, bag_dir: Path, timeout: float = 600.0,
            progress: Callable[[float], None] | None = None,
            domain_id: int | None = None) -> RosRun:
    """Fly ``scenario`` through separate node processes; the bag goes to ``bag_dir``.

    ``domain_id`` puts the run's four processes on their own ROS_DOMAIN_ID (default: the
    caller's), so that runs flown side by side never see each other's topics.

    Raises
    ------
    QuadError
        A node failed to start or the run did not finish within ``timeout`` wall seconds.
    """
    configure_dds()
    bag_dir = Path(bag_dir)
    if bag_dir.exists():
        import shutil

        shutil.rmtree(bag_dir)
    logs = bag_dir.parent / f"{bag_dir.name}_logs"
    logs.mkdir(parents=True, exist_ok=True)
    params = node_parameters(scenario, bag_dir)
    procs: dict[str, NodeProcess] = {}
    env = None if domain_id is None else {"ROS_DOMAIN_ID": str(int(domain_id))}
    start = time.monotonic()
    try:
        for name in NODES:
            procs[name] = NodeProcess(name, logs, params=params[name], env=env)
        sim = procs["sim_node"]
        while sim.alive():
            if time.monotonic() - start > timeout:
                raise QuadError(f"{scenario.name}: run did not finish within {timeout} s")
            for name, p in procs.items():
                if not p.alive() and name != "sim_node":
                    raise QuadError(f"{scenario.name}: {name} exited early with code "
                                    f"{p.returncode} (see {p.out_path})")
            if progress is not None:
                progress(time.monotonic() - start)
            time.sleep(0.1)
    finally:
        codes = {}
        # Controller and reference first (the controller's final safe command is recorded),
        # the recorder last so it closes the bag with everything in it.
        for name in ("mpc_node", "reference_node", "recorder_node", "sim_node"):
            p = procs.get(name)
            if p is not None:
                codes[name] = p.stop()
                p.close()
    return RosRun(scenario, bag_dir, time.monotonic() - start, codes, logs)


def progress_printer(scenario: Scenario, stream=sys.stderr) -> Callable[[float], None]:
    """A progress callback printing scenario, wall time and (at the end) the real-time factor."""
    last = [0.0]

    def show(elapsed: float) -> None:
        if elapsed - last[0] >= 1.0 and stream.isatty():
            last[0] = elapsed
            stream.write(f"\r  {scenario.name}: {elapsed:5.1f} s wall")
            stream.flush()

    return show
