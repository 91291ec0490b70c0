"""The work of a reproduction that is not a flight, in background processes.

A lockstep flight through the ROS graph waits on DDS round trips as much as it computes: on a
2-core machine a flight leaves part of the CPU idle. Everything else a reproduction computes
(each flight's analysis: bag -> RunData -> figures and verdict; the in-process twin of each ROS
run, which its RMSE is checked against; the in-process sweep runs) needs no ROS and no flight
to wait for it, so it runs here, in worker processes, while the graph flies the next runs
without a pause. The workers are ``SCHED_BATCH``: their fair share of the CPU (an idle-priority
worker, ``SCHED_IDLE``, starved behind the other engineers' jobs on the shared machine and made
``reproduce`` slower, not faster), but a node woken by its message is never kept waiting for
one (batch tasks do not preempt on wake-up; woken nodes preempt them).

The records are the ones :func:`~quad_mpc.tools.reproduce.runner.run_case` gives: the same
functions compute them, only in another process (the twin is computed by
:func:`~quad_mpc.tools.reproduce.runner.twin_tracking` before its flight's analysis starts,
and the analysis compares with it).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable, Iterator

__all__ = ["Background", "Done"]


def _batch() -> None:
    """Worker initializer: ``SCHED_BATCH`` (see the module's docstring); Ctrl-C is the
    parent's to handle (it ends the workers), SIGTERM ends a worker (the parent's handlers
    are inherited by the fork)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # A worker lives for many runs: its plants integrate with the compiled sub-steps from the
    # first (the same states bit for bit, quad_sim.plant; a twin of the longest run costs
    # 3.9 s of CPU instead of 5.9 s at load 15, its RMSE unchanged to the last digit).
    os.environ.setdefault("QUAD_SIM_NUMBA", "1")
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):
        pass                          # not Linux: the normal policy


def _twin(scenario: Any) -> dict:
    from quad_mpc.tools.reproduce.runner import twin_tracking

    return twin_tracking(scenario)


def _analyse(case: Any, rec: dict, out: Path, check: bool, local: dict | None) -> dict:
    from quad_mpc.tools.reproduce.runner import analyse_flight

    return analyse_flight(case, rec, out, check, local=local)


def _local(case: Any, out: Path) -> list[dict]:
    from quad_mpc.tools.reproduce.runner import run_records

    return run_records(case, out, check=False)


def _sweeps(records: list[dict], folder: Path) -> dict[str, str]:
    from quad_mpc.tools.reproduce.figures import sweep_figures
    from quad_mpc.tools.reproduce.runner import HEADLINE

    return sweep_figures(records, folder, HEADLINE)


class Done:
    """A result already there, with the ``result()`` of a future."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def result(self) -> Any:
        return self.value

    def done(self) -> bool:
        return True

    def exception(self) -> None:
        return None


class Background:
    """Worker processes for a reproduction's analyses, twins and in-process runs.

    Parameters
    ----------
    jobs : int
        Worker processes.
    twins : list of Case
        ROS cases whose in-process twin is computed (in this order: the flight order).
    local : list of Case
        In-process cases, run after the twins.
    out : Path
        The reproduction's folder.
    """

    def __init__(self, jobs: int, twins: list, local: list, out: Path) -> None:
        self.out = out
        # fork: a worker starts without importing again what this process has imported
        self.pool = ProcessPoolExecutor(max_workers=max(1, jobs), initializer=_batch,
                                        mp_context=multiprocessing.get_context("fork"))
        self.waiters = ThreadPoolExecutor(max_workers=16,
                                          thread_name_prefix="analysis")
        self.twins = {c.scenario.name: self.pool.submit(_twin, c.scenario) for c in twins}
        self.local = [(c, self.pool.submit(_local, c, out)) for c in local]
        self.analyses: dict[str, Any] = {}
        self.stopped = False

    def analyse(self, case: Any, rec: dict, check: bool,
                shown: Callable[[list[dict]], None]) -> Future:
        """The future of ``[record]`` of a flown case (``rec`` from ``fly_case``), analysed in
        a worker once its twin is there; ``shown(records)`` is called when it is."""
        twin = self.twins.get(case.scenario.name)

        def wait() -> list[dict]:
            local = None
            if twin is not None:
                try:
                    local = twin.result()
                except Exception:        # noqa: BLE001 - the analysis runs it again, records why
                    local = None
            try:
                recs = [self.pool.submit(_analyse, case, rec, self.out, check, local).result()]
            except BrokenProcessPool:    # a worker died: analyse here instead
                if self.stopped:
                    raise
                from quad_mpc.tools.reproduce.runner import analyse_flight

                recs = [analyse_flight(case, rec, self.out, check, local=local)]
            shown(recs)
            return recs

        future = self.analyses[case.scenario.name] = self.waiters.submit(wait)
        return future

    def sweep_figures(self, futures: list, folder: Path) -> Future:
        """The future of the Figure 2 and 3 files (``sweep_figures``' dict) of the records
        of ``futures`` (each of a list of records), drawn in a worker once they are all in."""

        def wait() -> dict[str, str]:
            records = [r for future in futures for r in future.result()]
            try:
                return self.pool.submit(_sweeps, records, folder).result()
            except BrokenProcessPool:
                if self.stopped:
                    raise
                return _sweeps(records, folder)

        return self.waiters.submit(wait)

    def local_results(self) -> Iterator[list[dict]]:
        """The records of each in-process case, in case order."""
        for case, future in self.local:
            try:
                yield future.result()
            except BrokenProcessPool:
                if self.stopped:
                    raise
                yield _local(case, self.out)

    def finished(self, cases: list) -> list[dict]:
        """The records analysed so far, in case order (after an interruption)."""
        local = dict((id(c), f) for c, f in self.local)
        out: list[dict] = []
        for case in cases:
            future = self.analyses.get(case.scenario.name) if case.ros else local.get(id(case))
            if (future is not None and future.done() and not future.cancelled()
                    and future.exception() is None):
                out.extend(future.result())
        return out

    def terminate(self) -> None:
        """Drop the work not started and end the workers now (what waits for them ends)."""
        self.stopped = True
        processes = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        self.waiters.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """Wait for the workers to end (every result has been taken)."""
        self.waiters.shutdown(wait=True)
        self.pool.shutdown(wait=True)
