"""Run a scenario through the ROS graph: the four nodes as separate processes, in lockstep.

Used by ``reproduce`` and by the end-to-end tests. The nodes are the installed executables
(``<prefix>/lib/quad_mpc/<exe>``, what ``ros2 run`` starts), configured with a generated ROS
params file derived from the :class:`~quad_mpc.scenario.Scenario`, so the ROS run and the
in-process run (:mod:`quad_mpc.closed_loop`) are built from the same values.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable


from quad_mpc.ros.dds import configure_dds
from quad_mpc.ros.process import Interrupted, NodeProcess, signals_deferred, signals_raising
from quad_mpc.scenario import Scenario, _plain
from quad_sim.errors import QuadError

NODES = ("reference_node", "recorder_node", "mpc_node", "sim_node")

#: Stop phases (the controller's final safe command is recorded; the recorder then closes the
#: bag with everything in it; the lockstep sim, waiting for a control, publishes nothing
#: meanwhile) and, after an interruption, each phase's grace [s] before SIGKILL: 4.5 s in all,
#: so a Ctrl-C ends every child within 5 s.
STOP_PHASES = ((("mpc_node", "reference_node"), 2.0), (("recorder_node",), 2.0),
               (("sim_node",), 0.5))


def stop_nodes(procs: dict[str, NodeProcess], interrupted: bool, bag_dir: Path) -> dict:
    """Stop every node by :data:`STOP_PHASES` (SIGINT, then SIGKILL); returns the exit codes.

    A finished run gives each phase 10 s; an interrupted one the grace of
    :data:`STOP_PHASES`. A recorder that had to be killed leaves an unclosed bag, which is
    reindexed here (it is complete afterwards).
    """
    from quad_mpc.bag import reindex_if_unclosed

    codes = {}
    for names, grace in STOP_PHASES:
        phase = [(name, procs[name]) for name in names if name in procs]
        for _, p in phase:
            p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + (grace if interrupted else 10.0)
        for name, p in phase:
            codes[name] = p.stop(timeout=max(0.05, deadline - time.monotonic()))
            p.close()
    if "recorder_node" in procs and codes.get("recorder_node") != 0:
        try:
            note = reindex_if_unclosed(bag_dir)
        except QuadError as exc:
            note = f"{bag_dir}: unreadable after the recorder ended: {exc}"
        if note:
            print(f"launch: {note}", file=sys.stderr)
    return codes


def node_parameters(scenario: Scenario, bag_dir: Path) -> dict[str, dict]:
    """ROS parameters of every node for ``scenario`` (one ``ros__parameters`` dict each)."""
    from quad_mpc.ros.node import to_param_value
    from quad_mpc.trajectories import reference_duration

    cfg = scenario.mpc_config()
    vehicle = {f"vehicle.{k}": ([float(x) for x in v] if isinstance(v, list) else float(v))
               for k, v in scenario.vehicle.to_dict().items()}
    duration = scenario.n_steps * cfg.Ts
    ref_duration = reference_duration(scenario.duration, cfg.N, cfg.Ts)
    traj = dict(scenario.trajectory)
    sim = {
        "mode": "lockstep", "control_period": float(cfg.Ts),
        "output_period": float(scenario.output_dt), "duration": float(duration),
        "lockstep_timeout": 10.0, "on_timeout": "stop", "min_state_subscribers": 1,
        "min_measurement_subscribers": 2,
        "start_delay": 1.0, "seed": int(scenario.seed), **vehicle,
        **{f"mismatch.{k}": float(scenario.mismatch.get(k, 1.0))
           for k in ("mass", "inertia", "kf", "km", "drag")},
        "plant.dt_internal": float(scenario.dt_internal),
        "plant.initial_state": [float(v) for v in scenario.initial_state],
        "plant.input_disturbances": json.dumps(_plain(list(scenario.input_disturbances))),
        "plant.external": json.dumps(_plain(list(scenario.external))),
        "sensor.indices": [int(i) for i in scenario.sensor_indices],
        "sensor.noise_std": ([0.0] if scenario.sensor_noise_std is None
                             else [float(v) for v in scenario.sensor_noise_std]),
    }
    mpc = {"mode": "lockstep", "measured_indices": [int(i) for i in scenario.sensor_indices],
           "wait_for_reference": True, **vehicle,
           **{f"mpc.{k}": to_param_value(v) for k, v in cfg.to_dict().items()},
           **{f"estimator.{k}": to_param_value(v)
              for k, v in scenario.estimator_config().to_dict().items()}}
    ref = {"trajectory.type": str(traj.pop("type")),
           "trajectory.params_yaml": json.dumps(_plain(traj)),
           "sample_dt": float(scenario.reference_dt), "duration": float(ref_duration),
           "start_time": 0.0, "use_sim_time": True}
    rec = {"output_dir": str(bag_dir), "compression": "zstd"}
    params = {"sim_node": sim, "mpc_node": mpc, "reference_node": ref, "recorder_node": rec}
    lower, upper = scenario.vehicle.input_bounds()
    rec["run_config"] = json.dumps(_plain({
        "scenario": scenario.to_mapping(), "seed": scenario.seed,
        "vehicle": scenario.vehicle.to_dict(), "control_period": float(cfg.Ts),
        "input_bounds_lower": lower.tolist(), "input_bounds_upper": upper.tolist(),
        **{k: v for k, v in params.items() if k != "recorder_node"}}))
    return params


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
            progress: Callable[[float], None] | None = None) -> RosRun:
    """Fly ``scenario`` through separate node processes; the bag goes to ``bag_dir``.

    Raises
    ------
    QuadError
        A node failed to start or the run did not finish within ``timeout`` wall seconds.
    Interrupted
        SIGINT or SIGTERM arrived: every node was stopped within 5 s (the bag is closed, or
        reindexed if the recorder had to be killed) before this is raised.
    """
    configure_dds()
    bag_dir = Path(bag_dir)
    if bag_dir.exists():
        import shutil

        shutil.rmtree(bag_dir)
    logs = bag_dir.parent / f"{bag_dir.name}_logs"
    logs.mkdir(parents=True, exist_ok=True)
    params = node_parameters(scenario, bag_dir)
    with signals_raising():      # SIGTERM too ends the run cleanly (its default: no cleanup)
        return _fly(scenario, bag_dir, timeout, progress, params, logs)


def _fly(scenario: Scenario, bag_dir: Path, timeout: float,
         progress: Callable[[float], None] | None, params: dict, logs: Path) -> RosRun:
    procs: dict[str, NodeProcess] = {}
    start = time.monotonic()
    interrupted = False
    try:
        for name in NODES:
            with signals_deferred() as got:      # a child started is a child stopped
                procs[name] = NodeProcess(name, logs, params=params[name])
            if got:
                raise Interrupted(got[0])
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
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        with signals_deferred() as got:          # a second Ctrl-C must not leave orphans
            codes = stop_nodes(procs, interrupted or bool(got), bag_dir)
        if got and not interrupted:
            raise Interrupted(got[0])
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
