"""Running the runs: one code path on Dask (a local cluster on this machine's cores by default,
or an existing cluster with ``--scheduler``), results handed back as each run finishes.

A local cluster binds its scheduler and workers to 127.0.0.1 and has no dashboard unless one
is asked for (then on 127.0.0.1 too). Every run executes :func:`execute_one` in a worker
process; with ``ros=True`` it flies the four node processes (``quad_mpc.ros.launch``) with
``ROS_DOMAIN_ID`` set per worker, so that runs in parallel workers do not see each other.
"""

from __future__ import annotations

import logging
import os
import signal
import time
import traceback
import zlib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

__all__ = ["DOMAIN_BASE", "cluster", "default_domain_base", "execute_one", "run_all",
           "summarize_record"]

#: ROS_DOMAIN_ID of worker 0 in ``--ros`` mode when the caller's environment sets none;
#: worker i uses (base + i) mod DOMAIN_COUNT.
DOMAIN_BASE = 40
#: Valid domains on Linux are 0..101 (above, the DDS port numbers leave the ephemeral range).
DOMAIN_COUNT = 102


def _domain_id(base: int) -> int:
    """This worker's ROS domain: base + its index (a LocalCluster names workers 0, 1, ...),
    else a stable hash of the worker's name within DOMAIN_COUNT."""
    try:
        from distributed import get_worker

        name = str(get_worker().name)
    except (ImportError, ValueError):
        name = str(os.getpid())
    index = int(name) if name.isdigit() else zlib.crc32(name.encode())
    return (base + index) % DOMAIN_COUNT


def summarize_record(rec: dict[str, Any]) -> dict[str, Any]:
    """A reproduce run record -> the flat result of one campaign run (what the cache keeps)."""
    from quad_mpc.tools.reproduce.runner import HEADLINE

    out: dict[str, Any] = {"error": rec.get("error", ""), "wall_time": rec.get("wall_time"),
                           "sim_time": rec.get("sim_time")}
    track = rec.get("tracking") or {}
    for ax in "xyz":
        t = track.get(ax) or {}
        out[f"rmse_{ax}"] = t.get("rmse")
        out[f"nrmse_{ax}"] = t.get(HEADLINE)
    v = rec["verdict"]
    out.update(verdict=v["level"], reasons="; ".join(v["reasons"]),
               max_tilt_deg=v["max_tilt_deg"], max_error_m=v["max_error_m"],
               final_error_m=v["final_error_m"], saturation_fraction=v["saturation_fraction"])
    return out


def default_domain_base() -> int:
    """The caller's ROS_DOMAIN_ID (so parallel sessions that chose distinct domains stay
    apart), else :data:`DOMAIN_BASE`."""
    value = os.environ.get("ROS_DOMAIN_ID", "")
    return int(value) if value.isdigit() else DOMAIN_BASE


def execute_one(mapping: dict[str, Any], ros: bool = False, bag_root: str | None = None,
                domain_base: int = DOMAIN_BASE) -> dict[str, Any]:
    """Fly one run (in a worker) and return its flat result; never raises: a run that fails
    in any way is a result with its error and the verdict ``lost``."""
    from quad_mpc.analysis.verdict import classify
    from quad_mpc.scenario import Scenario
    from quad_mpc.tools.reproduce.cases import Case
    from quad_mpc.tools.reproduce.runner import run_case

    start = time.perf_counter()
    extra: dict[str, Any] = {}
    try:
        scenario = Scenario.from_mapping(mapping)
        if ros:
            # NodeProcess passes os.environ to the node processes it starts.
            os.environ["ROS_DOMAIN_ID"] = str(_domain_id(domain_base))
            extra["ros_domain_id"] = int(os.environ["ROS_DOMAIN_ID"])
        out = Path(bag_root) if bag_root else Path.cwd()
        rec = run_case(Case(scenario, "campaign", ros=ros), out, check=False, figures=False)
        result = summarize_record(rec)
    except Exception as exc:  # noqa: BLE001 - a run that raises is a recorded failure
        last = traceback.extract_tb(exc.__traceback__)[-1]
        error = f"{type(exc).__name__}: {exc} (at {Path(last.filename).name}:{last.lineno})"
        result = summarize_record({"error": error, "verdict": classify(None, error).to_json()})
    if result.get("wall_time") is None:
        result["wall_time"] = time.perf_counter() - start
    result.update(extra)
    return result


@contextmanager
def cluster(scheduler: str | None = None, jobs: int | None = None,
            dashboard: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: connected to ``scheduler``, or to a new LocalCluster of
    ``jobs`` single-threaded worker processes (default: every core) on 127.0.0.1."""
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    if dashboard and not dashboard.split(":")[0] in ("127.0.0.1", "localhost"):
        dashboard = f"127.0.0.1:{dashboard.rsplit(':', 1)[-1]}"
    # The scheduler always serves HTTP (health and metrics routes; the dashboard only when
    # asked): on 127.0.0.1 and a free port, not the default 8787 another cluster may hold.
    http = {"dashboard": dashboard is not None, "dashboard_address": dashboard or "127.0.0.1:0"}
    # The worker processes start with SIGINT ignored (inherited through exec): a Ctrl-C
    # reaches every process of the terminal's group, and workers that die of it before this
    # process closes the cluster print pages of heartbeat tracebacks; this process alone takes
    # the signal and closes the workers, then the scheduler.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        local = LocalCluster(n_workers=max(1, jobs or os.cpu_count() or 1), threads_per_worker=1,
                             processes=True, host="127.0.0.1", dashboard_address=dashboard,
                             scheduler_kwargs=http, silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
    with local, Client(local) as client:
        yield client


def run_all(client: Any, tasks: Iterable[tuple[str, dict]], on_result: Callable,
            ros: bool = False, bag_root: str | None = None,
            domain_base: int = DOMAIN_BASE) -> int:
    """Submit ``tasks`` (cache key, scenario mapping) and call ``on_result(key, result)`` as
    each one finishes (in the calling process, so the caller saves it at once).

    Returns the number of results received. KeyboardInterrupt cancels what has not finished
    and propagates; everything handed to ``on_result`` before is kept.
    """
    from distributed import as_completed

    futures = {}
    for key, mapping in tasks:
        fut = client.submit(execute_one, mapping, ros, bag_root, domain_base, key=f"run-{key}",
                            pure=False)
        futures[fut] = key
    done = 0
    try:
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - the worker itself died
                from quad_mpc.analysis.verdict import classify

                error = f"worker failed: {type(exc).__name__}: {exc}"
                result = summarize_record({"error": error,
                                           "verdict": classify(None, error).to_json()})
            on_result(futures[fut], result)
            done += 1
    except BaseException:
        client.cancel(list(futures))
        raise
    return done
