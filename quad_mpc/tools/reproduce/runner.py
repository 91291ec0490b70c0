"""One case -> one record: run it (ROS graph or in process), evaluate, judge, draw."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

from quad_mpc.tools.reproduce.cases import Case
from quad_sim.errors import QuadError

__all__ = ["HEADLINE", "SECONDARY", "analyse_flight", "fly_case", "run_case", "run_fleet_case",
           "twin_tracking"]

#: The headline normalization of every table, sentence and summary (stdout, report, README):
#: RMSE / RMS(reference) x 100, defined on every axis of the paper's trajectories (the
#: circle's constant z included, where the range normalization is undefined).
HEADLINE = "nrmse_rms_pct"
#: The secondary normalization, always named: RMSE / (max - min of the reference) x 100.
SECONDARY = "nrmse_range_pct"


def _rmse(track: dict) -> list[float]:
    return [track[ax]["rmse"] for ax in "xyz"]


def run_case(case: Case, out: Path, check: bool = True, figures: bool = True,
             progress: Callable[[float], None] | None = None,
             domain_id: int | None = None, cancel: Any = None,
             pool: Any = None) -> dict[str, Any]:
    """Run ``case`` and return its record (what report.json holds per run).

    Parameters
    ----------
    case : Case
        ``case.ros`` selects the ROS graph (bag under ``out/<name>/``) or the in-process loop.
    out : Path
        The reproduction's folder (figures go to ``out/figures/``).
    check : bool
        For a ROS run, also run it in process and store the largest RMSE difference.
    figures : bool
        Draw Fig. 5 and Fig. 4 of the run.
    progress : callable, optional
        Called with the elapsed wall time [s] while a ROS run flies.
    domain_id : int, optional
        ROS_DOMAIN_ID of a ROS run's processes (default: this process's).
    cancel : threading.Event, optional
        Stops a ROS run flown in a worker thread (see :func:`quad_mpc.ros.launch.run_ros`).
    pool : quad_mpc.ros.process.NodePool, optional
        Served node processes on ``domain_id`` that fly the ROS run (kept for the next).
    """
    from quad_mpc import closed_loop

    if case.ros:
        rec = fly_case(case, out, progress, domain_id, cancel, pool)
        return analyse_flight(case, rec, out, check, figures)
    s = case.scenario
    rec = _record(case, s)
    run = None
    try:
        run = closed_loop.run(s)
        rec["wall_time"] = run.wall_time
        if run.error:
            rec["error"] = run.error
    except (QuadError, ValueError, OSError) as exc:
        rec["error"] = rec["error"] or f"{type(exc).__name__}: {exc}"
    return _judge(case, s, rec, run, out, check, figures, out / s.name / "analysis.json")


def fly_case(case: Case, out: Path, progress: Callable[[float], None] | None = None,
             domain_id: int | None = None, cancel: Any = None,
             pool: Any = None) -> dict[str, Any]:
    """The ROS flight of ``case`` (a single vehicle): its record with the flight's fields
    (wall time, bag, logs, exit codes, or the error), not yet analysed (see
    :func:`analyse_flight`; ``reproduce`` analyses a flight in another process while the
    graph flies the next). Parameters as for :func:`run_case`."""
    from quad_mpc.ros import launch

    s = case.scenario
    rec = _record(case, s)
    try:
        ros = launch.run_ros(s, out / s.name, progress=progress,
                             domain_id=None if pool is not None else domain_id,
                             cancel=cancel, pool=pool)
        _ros_fields(rec, ros)
    except (QuadError, ValueError, OSError) as exc:
        rec["error"] = rec["error"] or f"{type(exc).__name__}: {exc}"
    return rec


def analyse_flight(case: Case, rec: dict[str, Any], out: Path, check: bool = True,
                   figures: bool = True, local: dict | None = None) -> dict[str, Any]:
    """The record of a flight :func:`fly_case` returned, analysed from its bag: what
    :func:`run_case` returns for a ROS case. ``local``: the in-process twin's tracking
    (:func:`twin_tracking`) when already computed (else, with ``check``, it is computed
    here)."""
    from quad_mpc.analysis import extract

    s = case.scenario
    run = None
    if "bag" in rec:
        try:
            run = extract(Path(rec["bag"]))
        except (QuadError, ValueError, OSError) as exc:
            rec["error"] = rec["error"] or f"{type(exc).__name__}: {exc}"
    return _judge(case, s, rec, run, out, check, figures, out / s.name / "analysis.json",
                  local)


def twin_tracking(scenario: Any) -> dict[str, Any]:
    """The tracking figures (``AnalysisResult.to_json()["tracking"]``) of ``scenario`` run in
    process: what a ROS run of it is checked against (bit-identical in lockstep)."""
    from quad_mpc import closed_loop
    from quad_mpc.analysis import evaluate

    return evaluate(closed_loop.run(scenario)).to_json()["tracking"]


def run_fleet_case(case: Case, out: Path, check: bool = True, figures: bool = True,
                   progress: Callable[[float], None] | None = None,
                   domain_id: int | None = None, cancel: Any = None) -> list[dict[str, Any]]:
    """Run a fleet case (``case.scenario`` a :class:`~quad_mpc.fleet.Fleet`): one flight, one
    bag under ``out/<fleet>/``; one record per vehicle, as :func:`run_case` gives for a
    scenario (named ``<fleet>_<vehicle>``, with ``fleet`` and ``namespace``). In process
    (``case.ros`` false) each vehicle flies alone: the same numbers (quad_mpc.fleet)."""
    from quad_mpc import closed_loop
    from quad_mpc.analysis import extract

    fleet = case.scenario
    error, ros, wall = "", None, 0.0
    if case.ros:
        from quad_mpc.ros import launch

        try:
            ros = launch.run_ros(fleet, out / fleet.name, progress=progress,
                                 domain_id=domain_id, cancel=cancel)
        except (QuadError, ValueError, OSError) as exc:
            error = f"{type(exc).__name__}: {exc}"
    records = []
    for ns, s in fleet:
        rec = _record(case, s)
        rec.update(fleet=fleet.name, namespace=ns)
        rec["error"] = error
        run = None
        try:
            if ros is not None:
                _ros_fields(rec, ros)
                run = extract(ros.bag_dir, ns)
            elif not case.ros:
                run = closed_loop.run(s)
                rec["wall_time"] = run.wall_time
                wall += run.wall_time
                rec["error"] = run.error
        except (QuadError, ValueError, OSError) as exc:
            rec["error"] = rec["error"] or f"{type(exc).__name__}: {exc}"
        records.append(_judge(case, s, rec, run, out, check, figures,
                              out / fleet.name / f"analysis_{ns[1:]}.json"))
    return records


def run_records(case: Case, out: Path, **kwargs: Any) -> list[dict[str, Any]]:
    """The records of a case: one (:func:`run_case`), or one per vehicle of a fleet
    (:func:`run_fleet_case`); ``kwargs`` go to that function."""
    from quad_mpc.fleet import Fleet

    if isinstance(case.scenario, Fleet):
        kwargs.pop("pool", None)       # a fleet flies in processes of its own
        return run_fleet_case(case, out, **kwargs)
    return [run_case(case, out, **kwargs)]


def _record(case: Case, s: Any) -> dict[str, Any]:
    return {"name": s.name, "group": case.group, "labels": case.labels,
            "path": "ros" if case.ros else "in-process", "duration": s.duration,
            "preset": s.preset, "error": ""}


def _ros_fields(rec: dict[str, Any], ros: Any) -> None:
    rec.update(wall_time=ros.wall_time, bag=str(ros.bag_dir), logs=str(ros.logs),
               exit_codes=ros.exit_codes)
    if not ros.ok:
        rec["error"] = f"node exit codes {ros.exit_codes} (logs in {ros.logs})"


def _judge(case: Case, s: Any, rec: dict[str, Any], run: Any, out: Path, check: bool,
           figures: bool, analysis_path: Path, local: dict | None = None) -> dict[str, Any]:
    """Evaluate ``run`` (None: it failed) into ``rec``: figures, in-process check (against
    ``local``, the twin's tracking, if given), verdict."""
    from quad_mpc.analysis import evaluate
    from quad_mpc.analysis.verdict import classify
    from quad_mpc.tools.reproduce.figures import run_figures

    result = None
    try:
        if run is None:
            raise QuadError(rec["error"] or "no run data")
        result = evaluate(run)
        data = result.to_json()
        if case.ros:
            analysis_path.write_text(json.dumps(data, indent=2))
        rec["sim_time"] = data["duration"]["sim"]
        rec["real_time_factor"] = rec["sim_time"] / max(rec["wall_time"], 1e-9)
        rec["tracking"] = data["tracking"]
        rec["step"] = data["step"]
        rec["control"] = data["control"]
        rec["warnings"] = data["warnings"]
        if case.ros and check:
            if local is None:
                local = twin_tracking(s)
            rec["in_process_max_diff"] = max(abs(a - b) for a, b in zip(
                _rmse(rec["tracking"]), _rmse(local)))
    except (QuadError, ValueError, OSError) as exc:
        rec["error"] = rec["error"] or f"{type(exc).__name__}: {exc}"
    err = None if result is None else result.position - result.reference
    verdict = classify(run, rec["error"], err)
    rec["verdict"] = verdict.to_json()
    if figures and result is not None and case.group in ("table2", "user"):
        try:
            rec["figures"] = run_figures(result, out / "figures", s.name, verdict.level)
        except (QuadError, ValueError, OSError) as exc:
            rec["error"] = rec["error"] or f"figures: {type(exc).__name__}: {exc}"
    return rec
