"""The /diagnostics tasks of the nodes: each maps a node's own counters onto a
:class:`quad_mpc.diagnostics.TaskStatus` once a second (``QuadNode.diagnose``).

Levels (a count is judged by its growth over the last period, so a past incident clears):

- simulator ``lockstep`` (``realtime``): ERROR on a lockstep timeout, WARN on a re-sent
  measurement, a rejected or lost control, and in realtime mode a lag behind the wall clock of
  more than :data:`REALTIME_LAG_WARN` (ERROR beyond :data:`REALTIME_LAG_ERROR`); STALE before
  the run starts;
- controller ``controller``: WARN when a solve took longer than the solver's ``time_limit``
  (the budget), on fallbacks, solver failures, rejected inputs, lost messages; ERROR when a
  solve took longer than the control period; STALE before the first step;
- recorder ``recording``: WARN on messages missing from stamp gaps and when the file lags the
  reception by more than :data:`WRITE_LAG_WARN` times ``flush_period`` (ERROR beyond
  :data:`WRITE_LAG_ERROR` s); STALE before the first message;
- reference ``reference``: OK with the revision and trajectory.
"""

from __future__ import annotations

import time
from typing import Any

from quad_mpc.diagnostics import ERROR, OK, STALE, WARN, Increase, TaskStatus, Window

#: [s] realtime lag (simulated time behind the wall clock since the start) judged WARN/ERROR.
REALTIME_LAG_WARN = 0.1
REALTIME_LAG_ERROR = 1.0
#: Write lag (oldest message not yet in the file) judged WARN above this many flush periods,
#: ERROR above :data:`WRITE_LAG_ERROR` seconds.
WRITE_LAG_WARN = 3.0
WRITE_LAG_ERROR = 10.0


def _grew(status: TaskStatus, increase: Increase, key: str, total: float, level, what: str
          ) -> None:
    """Add the running total ``key`` and merge ``level`` with ``"<n> <what>"`` if it grew."""
    status.add(key, total)
    grown = increase(total, key)
    if grown:
        status.merge(level, f"{grown} {what} in the last period")


class SimulatorHealth:
    """sim_node's task: lockstep waits (measurement to control, wall time), re-sends,
    timeouts, rejected and lost controls, the real-time factor and (realtime mode) the lag."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.increase = Increase()
        self.waits_seen = 0
        self.last = None            # (wall, simulated ns) at the last report
        self.start = None           # (wall, simulated ns) at the first report after the start

    def __call__(self, status: TaskStatus) -> None:
        n = self.node
        if not n.started:
            status.summary(STALE, "waiting for a controller to confirm the run")
            return
        p = n.protocol   # the simulator side of the lockstep protocol holds the counts
        now, sim_ns = time.monotonic(), n.sim.t_ns
        status.add("simulated time [s]", sim_ns * 1e-9)
        waits = p.latencies[self.waits_seen:]
        self.waits_seen = len(p.latencies)
        status.add("control steps", len(p.latencies))
        if waits:
            status.add("lockstep wait mean [s]", sum(waits) / len(waits))
            status.add("lockstep wait max [s]", max(waits))
        if self.last is not None and now > self.last[0]:
            status.add("real-time factor", (sim_ns - self.last[1]) * 1e-9 / (now - self.last[0]))
        self.last = (now, sim_ns)
        if self.start is None:
            self.start = (now, sim_ns)
        _grew(status, self.increase, "lockstep timeouts", p.timeouts, ERROR,
              "lockstep timeout(s)")
        _grew(status, self.increase, "measurements re-sent", p.resent_total, WARN,
              "measurement(s) re-sent")
        _grew(status, self.increase, "controls rejected", n.rejected + p.guard.rejected, WARN,
              "control(s) rejected")
        _grew(status, self.increase, "controls lost", p.control_gaps.partner.missing, WARN,
              "control(s) lost")
        if n.mode == "realtime":
            lag = (now - self.start[0]) - (sim_ns - self.start[1]) * 1e-9
            status.check("real-time lag [s]", lag, REALTIME_LAG_WARN, REALTIME_LAG_ERROR,
                         "behind the wall clock by [s]")
        if not status.message:
            status.summary(OK, "run ended" if n.finished else "running")


class ControllerHealth:
    """mpc_node's task: solve times of the last period against the solver's budget
    (``time_limit``) and the control period, fallbacks, failures, rejections, losses."""

    def __init__(self, node: Any, solve_times: Window) -> None:
        self.node, self.solve_times = node, solve_times
        self.increase = Increase()

    def __call__(self, status: TaskStatus) -> None:
        n = self.node
        steps, mean, peak = self.solve_times.take()
        totals = n.responder.totals()
        if n.supervisor.last_stamp is None:
            status.summary(STALE, "no control step yet")
            return
        cfg = n.mpc_config
        status.add("steps in the last period", steps)
        status.add("solve time budget [s]", cfg.time_limit)
        status.add("control period [s]", cfg.Ts)
        if steps:
            status.add("solve time mean [s]", mean)
            status.check("solve time max [s]", peak, cfg.time_limit, cfg.Ts,
                         "solve time over budget [s]")
        for key, level, what in (("fallbacks_total", WARN, "fallback command(s)"),
                                 ("solver_failures_total", WARN, "solver failure(s)"),
                                 ("rejected_inputs_total", WARN, "input(s) rejected"),
                                 ("stamp_rejections_total", WARN, "stamp rejection(s)"),
                                 ("messages_lost_total", WARN, "message(s) lost")):
            _grew(status, self.increase, key.removesuffix("_total").replace("_", " "),
                  totals[key], level, what)
        if not status.message:
            status.summary(OK, "solving within budget")


class RecorderHealth:
    """recorder_node's task: messages recorded, the write lag (oldest message not yet in the
    file) and messages missing from stamp gaps."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.increase = Increase()

    def __call__(self, status: TaskStatus) -> None:
        n = self.node
        if n.first_rx is None:
            status.summary(STALE, "nothing received yet")
            return
        status.add("messages recorded", sum(s.count for s in n.stats.values()))
        status.add("topics", len(n.stats))
        lag = n.writer.unflushed_age
        status.check("write lag [s]", lag, WRITE_LAG_WARN * n.flush_period
                     if n.flush_period else None, WRITE_LAG_ERROR, "file behind reception by [s]")
        missing = 0
        for stats in n.stats.values():
            gaps = stats.gaps()
            missing += gaps[0] if gaps else 0
        _grew(status, self.increase, "messages missing (stamp gaps)", missing, WARN,
              "message(s) missing")
        if not status.message:
            status.summary(OK, "recording")


class ReferenceHealth:
    """reference_node's task: the revision published and its trajectory."""

    def __init__(self, node: Any) -> None:
        self.node = node

    def __call__(self, status: TaskStatus) -> None:
        n = self.node
        status.add("revision", n.revision)
        status.add("trajectory", n.active_traj.name)
        status.summary(OK, f"revision {n.revision} published")
