"""Run a scenario through the ROS graph: the four nodes as separate processes, in lockstep.

Used by ``reproduce`` and by the end-to-end tests. The nodes are the installed executables
(``<prefix>/lib/quad_mpc/<exe>``, what ``ros2 run`` starts), configured with a generated ROS
params file derived from the :class:`~quad_mpc.scenario.Scenario`, so the ROS run and the
in-process run (:mod:`quad_mpc.closed_loop`) are built from the same values.

A :class:`~quad_mpc.fleet.Fleet` flies as one graph: per vehicle a reference_node and an
mpc_node in its namespace (``-r __ns:=/<vehicle>``), one fleet_node simulating every vehicle on
one /clock (each vehicle's sim_node parameters in its ``/<vehicle>/sim_node`` section), and one
recorder recording every vehicle's topics into one bag (``run_config`` metadata: the shared keys
and, under ``fleet``, each vehicle's). Node logs go to ``<logs>/<vehicle>/``.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable


from quad_mpc.ros.dds import configure_dds
from quad_mpc.ros.process import NodePool, NodeProcess, ServedRun
from quad_mpc.scenario import Scenario, plain
from quad_mpc.signals import Interrupted, signals_deferred, signals_raising
from quad_sim.errors import QuadError

if TYPE_CHECKING:
    from quad_mpc.fleet import Fleet

NODES = ("reference_node", "recorder_node", "mpc_node", "sim_node")

#: sim_node's ``start_delay`` [s] once the start handshake holds: what a recorder that joined
#: with the others needs until every writer (the controller's too) has matched its readers.
#: Fresh processes discover each other first (1 s); the served processes of a warm
#: :class:`~quad_mpc.ros.process.NodePool` know each other already and match a run's new
#: endpoints within milliseconds (bench/bench_lockstep.py: nothing lost with no delay at all).
START_DELAY, WARM_START_DELAY = 1.0, 0.1

#: Stop phases (the controller's final safe command is recorded; the recorder then closes the
#: bag with everything in it; the lockstep sim, waiting for a control, publishes nothing
#: meanwhile) and, after an interruption, each phase's grace [s] before SIGKILL: 4.5 s in all,
#: so a Ctrl-C ends every child within 5 s.
STOP_PHASES = ((("mpc_node", "reference_node"), 2.0), (("recorder_node",), 2.0),
               (("sim_node", "fleet_node"), 0.5))


def stop_nodes(procs: dict[str, NodeProcess], interrupted: bool, bag_dir: Path) -> dict:
    """Stop every node by :data:`STOP_PHASES` (SIGINT, then SIGKILL); returns the exit codes.

    A finished run gives each phase 10 s; an interrupted one the grace of
    :data:`STOP_PHASES`, and a served run's process (:class:`~quad_mpc.ros.process.NodePool`)
    then ends too, so that every child is gone within the 5 s of a one-run process. A recorder
    that had to be killed leaves an unclosed bag, which is
    reindexed here (it is complete afterwards).
    """
    from quad_mpc.bag import reindex_if_unclosed

    codes = {}
    for names, grace in STOP_PHASES:
        # keys are executables, or <vehicle>/<executable> in a fleet
        phase = [(key, p) for key, p in procs.items() if key.rsplit("/", 1)[-1] in names]
        for _, p in phase:
            if interrupted and isinstance(p, ServedRun):
                p.server.popen.send_signal(signal.SIGINT)   # the run and its server end
            else:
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


#: Coarsest spacing [ns] of /clock and /quad/odom in a ``reproduce`` run: the control instants
#: at most this far apart (both are derived from /quad/state, which keeps every output point).
MIRROR_PERIOD_NS = 100_000_000


def mirror_period(control_period: float) -> float:
    """The /clock and /quad/odom grid of a run [s]: the smallest multiple of
    ``control_period`` [s] that is at least :data:`MIRROR_PERIOD_NS`, on the integer-ns grid
    that sim_node and its parameter check use."""
    ts_ns = round(control_period * 1e9)
    return max(1, -(-MIRROR_PERIOD_NS // ts_ns)) * ts_ns * 1e-9


def node_models(scenario: Scenario, bag_dir: Path,
                start_delay: float = START_DELAY) -> dict[str, Any]:
    """The validated parameters (quad_mpc.config.nodes schemas) of every node for
    ``scenario`` (``start_delay``: sim_node's, see :data:`START_DELAY`)."""
    from quad_mpc.config.nodes import (RecorderNodeParams, ReferenceNodeParams,
                                       SimNodeParams)
    from quad_mpc.trajectories import reference_duration

    cfg = scenario.mpc_config()
    vehicle = scenario.vehicle.to_dict()
    sim = SimNodeParams(
        mode="lockstep", control_period=cfg.Ts, output_period=scenario.output_dt,
        duration=scenario.n_steps * cfg.Ts, lockstep_timeout=10.0, on_timeout="stop",
        min_state_subscribers=1, min_measurement_subscribers=2, start_delay=start_delay,
        mirror_period=mirror_period(cfg.Ts), seed=scenario.seed, vehicle=vehicle,
        plant={"mismatch": dict(scenario.mismatch), "dt_internal": scenario.dt_internal,
               "initial_state": scenario.initial_state,
               "input_disturbances": plain(list(scenario.input_disturbances)),
               "external": plain(list(scenario.external))},
        sensor={"indices": scenario.sensor_indices, "noise_std": scenario.sensor_noise_std})
    mpc = _controller_params(scenario)(
        mode="lockstep", measured_indices=scenario.sensor_indices, wait_for_reference=True,
        vehicle=vehicle, mpc=cfg.to_dict(), estimator=scenario.estimator_config().to_dict(),
        **_plugin_values(scenario))
    ref = ReferenceNodeParams(
        trajectory=plain(dict(scenario.trajectory)), sample_dt=scenario.reference_dt,
        duration=reference_duration(scenario.duration, cfg.N, cfg.Ts), start_time=0.0)
    return {"sim_node": sim, "mpc_node": mpc, "reference_node": ref,
            "recorder_node": RecorderNodeParams(output_dir=str(bag_dir), compression="zstd")}


def _controller_params(scenario: Scenario) -> Any:
    """mpc_node's schema flying the scenario's controller (quad_mpc.controllers.params)."""
    from quad_mpc.controllers.params import node_spec

    return node_spec(scenario.controller).schema


def _plugin_values(scenario: Scenario) -> dict[str, Any]:
    """The controller's name and, for a plugin other than mpc, its settings section."""
    from quad_mpc.controllers.registry import DEFAULT

    if scenario.controller == DEFAULT:
        return {}
    return {"controller": scenario.controller,
            scenario.controller: dict(scenario.controller_settings)}


def node_parameters(scenario: Scenario, bag_dir: Path,
                    start_delay: float = START_DELAY) -> dict[str, dict]:
    """ROS parameters of every node for ``scenario`` (one ``ros__parameters`` dict each),
    flattened from :func:`node_models` by :func:`quad_mpc.config.params.parameters`."""
    from quad_mpc.config.params import parameters

    params = {name: parameters(model) for name, model in node_models(
        scenario, bag_dir, start_delay).items()}
    # In lockstep the controller answers each measurement by its stamp and checks stamps
    # against the previous one; on wall time it takes no /clock: one reader less for every
    # /clock on the critical path (bench/bench_lockstep.py: 0.09 ms less mpc_node CPU per
    # control step at 50 Hz).
    params["mpc_node"]["use_sim_time"] = False
    rec = {"output_dir": str(bag_dir), "compression": "zstd"}
    rec["run_config"] = json.dumps(_run_config(scenario, params), default=_json_default)
    params["recorder_node"] = rec
    return params


def _run_config(scenario: Scenario, params: dict[str, dict]) -> dict:
    """The recorder's ``run_config`` of one vehicle: scenario, bounds, the nodes' parameters."""
    lower, upper = scenario.vehicle.input_bounds()
    return plain({
        "scenario": scenario.to_mapping(), "seed": scenario.seed,
        "vehicle": scenario.vehicle.to_dict(), "control_period": float(scenario.control_period),
        "input_bounds_lower": lower.tolist(), "input_bounds_upper": upper.tolist(),
        **{k: v for k, v in params.items() if k != "recorder_node"}})


@dataclass
class NodeRun:
    """One process of a run: executable, parameters (``/**``), named sections, arguments and
    the log subdirectory (the vehicle's in a fleet)."""

    exe: str
    params: dict
    args: tuple[str, ...] = ()
    sections: dict | None = None
    group: str = ""


def processes(scenario: "Scenario | Fleet", bag_dir: Path,
              start_delay: float = START_DELAY) -> dict[str, NodeRun]:
    """The processes of a run, in start order (the simulator last), by key: the executable's
    name, ``<vehicle>/<executable>`` for a fleet's per-vehicle nodes (``start_delay``: a
    single vehicle's sim_node's, see :data:`START_DELAY`)."""
    from quad_mpc.fleet import Fleet

    if not isinstance(scenario, Fleet):
        params = node_parameters(scenario, bag_dir, start_delay)
        return {name: NodeRun(name, params[name]) for name in NODES}
    from quad_mpc.topics import topics_in

    per = {ns: node_parameters(s, bag_dir) for ns, s in scenario}
    names = [ns[1:] for ns in scenario.namespaces]
    recorded = [t for ns in scenario.namespaces for key, t in topics_in(ns).items()
                if key != "clock"] + [topics_in()["clock"]]
    rec = {"output_dir": str(bag_dir), "compression": "zstd", "topics": recorded,
           "run_config": json.dumps(plain({
               "scenario": scenario.to_mapping(), "control_period": scenario.control_period,
               "vehicles": scenario.namespaces,
               "fleet": {ns: _run_config(s, per[ns]) for ns, s in scenario}}),
               default=_json_default)}
    out: dict[str, NodeRun] = {}
    for exe in ("reference_node", "recorder_node", "mpc_node"):
        if exe == "recorder_node":
            out[exe] = NodeRun(exe, rec)
            continue
        for ns, name in zip(scenario.namespaces, names):
            out[f"{name}/{exe}"] = NodeRun(exe, per[ns][exe], ("-r", f"__ns:={ns}"),
                                           group=name)
    out["fleet_node"] = NodeRun("fleet_node", {"vehicles": names}, sections={
        f"{ns}/sim_node": per[ns]["sim_node"] for ns in scenario.namespaces})
    return out


def _json_default(value: Any) -> Any:
    return str(value)


@dataclass
class RosRun:
    """Outcome of one scenario (or fleet) through the ROS graph."""

    scenario: "Scenario | Fleet"
    bag_dir: Path
    wall_time: float
    exit_codes: dict
    logs: Path

    @property
    def ok(self) -> bool:
        return all(code == 0 for code in self.exit_codes.values())


def run_ros(scenario: "Scenario | Fleet", bag_dir: Path, timeout: float = 600.0,
            progress: Callable[[float], None] | None = None,
            domain_id: int | None = None,
            cancel: threading.Event | None = None,
            monitor: Callable[[dict[str, NodeProcess]], None] | None = None,
            pool: NodePool | None = None) -> RosRun:
    """Fly ``scenario`` (or a fleet) through separate node processes; the bag goes to
    ``bag_dir``.

    ``domain_id`` puts the run's processes on their own ROS_DOMAIN_ID (default: the
    caller's), so that runs flown side by side never see each other's topics. ``cancel`` stops
    the run as a SIGINT would (signals only reach the main thread; a run flown in a worker
    thread is stopped through it). ``monitor``, if given, is called with the node processes
    (name -> NodeProcess) every time the run is polled (every 0.1 s; e.g. their CPU times).
    ``pool`` runs the nodes in its served processes (started on their first run, kept for the
    next: no process start-up, no discovery) instead of four new processes; its domain is the
    run's (``domain_id`` must then be None or the pool's). A fleet's processes are always new.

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
    from quad_mpc.fleet import Fleet

    warm = pool is not None and not isinstance(scenario, Fleet) and pool.warm(NODES)
    params = processes(scenario, bag_dir, WARM_START_DELAY if warm else START_DELAY)
    with signals_raising():      # SIGTERM too ends the run cleanly (its default: no cleanup)
        return _fly(scenario, bag_dir, timeout, progress, params, logs, domain_id, cancel,
                    monitor, pool)


def _fly(scenario: "Scenario | Fleet", bag_dir: Path, timeout: float,
         progress: Callable[[float], None] | None, params: dict[str, NodeRun], logs: Path,
         domain_id: int | None, cancel: threading.Event | None,
         monitor: Callable[[dict[str, NodeProcess]], None] | None = None,
         pool: NodePool | None = None) -> RosRun:
    from quad_mpc.fleet import Fleet

    procs: dict[str, NodeProcess] = {}
    if isinstance(scenario, Fleet):
        pool = None               # a fleet's processes differ from a single vehicle's
    if pool is not None and domain_id is not None and domain_id != pool.domain_id:
        raise QuadError(f"run on domain {domain_id} with a node pool on {pool.domain_id}")

    env = None if domain_id is None else {"ROS_DOMAIN_ID": str(int(domain_id))}
    start = time.monotonic()
    interrupted = False
    try:
        for name, run in params.items():
            with signals_deferred() as got:      # a child started is a child stopped
                procs[name] = (pool.run(run.exe, logs / run.group, run.params, run.args)
                               if pool is not None else
                               NodeProcess(run.exe, logs / run.group, params=run.params,
                                           args=run.args, env=env, sections=run.sections))
            if got:
                raise Interrupted(got[0])
        sim_key = "fleet_node" if "fleet_node" in procs else "sim_node"
        sim = procs[sim_key]
        while sim.alive():
            if cancel is not None and cancel.is_set():
                raise Interrupted(signal.SIGINT)
            if time.monotonic() - start > timeout:
                raise QuadError(f"{scenario.name}: run did not finish within {timeout} s")
            for name, p in procs.items():
                if not p.alive() and name != sim_key:
                    raise QuadError(f"{scenario.name}: {name} exited early with code "
                                    f"{p.returncode} (see {p.out_path})")
            if progress is not None:
                progress(time.monotonic() - start)
            if monitor is not None:
                monitor(procs)
            try:
                sim.wait(0.1)            # returns as soon as the run ends
            except subprocess.TimeoutExpired:
                pass
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        with signals_deferred() as got:          # a second Ctrl-C must not leave orphans
            codes = stop_nodes(procs, interrupted or bool(got), bag_dir)
        if got and not interrupted:
            raise Interrupted(got[0])
    return RosRun(scenario, bag_dir, time.monotonic() - start, codes, logs)
