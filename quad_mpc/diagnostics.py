"""Node health in the ``diagnostic_updater`` convention, without ROS.

Every node publishes ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` once a second
(wall time): one status per task, named ``<node>: <task>``, with a level (OK, WARN, ERROR,
STALE), a one-line message and key-values. A node registers its tasks on an :class:`Updater`;
each task is a callback that fills in a :class:`TaskStatus` from counters the node keeps
anyway, so nothing is added to the lockstep path. The ROS side (the publisher, the timer and the
message conversion) is :meth:`quad_mpc.ros.node.QuadNode.diagnose`.

The ROS 2 ``diagnostic_updater`` package is not available as a wheel here, and its Python
updater is a ROS node helper (timers, parameters); this is the part of it that can be tested
without ROS, with the same naming, levels and summary-merging rules.

Examples
--------
>>> updater = Updater("mpc_node", hardware_id="quad")
>>> fallbacks = Increase()
>>> def controller(status):
...     status.add("fallbacks", 3)
...     if fallbacks(3):
...         status.merge(WARN, "fallback commands")
>>> updater.add("controller", controller)
>>> [(s.name, s.level.name, s.message) for s in updater.update()]
[('mpc_node: controller', 'WARN', 'fallback commands')]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable


class Level(IntEnum):
    """``diagnostic_msgs/DiagnosticStatus`` levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


OK, WARN, ERROR, STALE = Level.OK, Level.WARN, Level.ERROR, Level.STALE


def text(value: object) -> str:
    """A key-value's value as text: floats with 6 significant digits, the rest as ``str``."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


@dataclass
class TaskStatus:
    """What one task reports: the counterpart of ``DiagnosticStatusWrapper``.

    ``summary`` sets level and message, ``merge`` raises the level to at least the given one
    and appends its message (``diagnostic_updater``'s ``mergeSummary``: the messages of the
    worst level are kept, joined with ``"; "``), ``add`` appends a key-value.
    """

    level: Level = OK
    message: str = ""
    values: list[tuple[str, str]] = field(default_factory=list)

    def summary(self, level: Level, message: str) -> None:
        self.level, self.message = Level(level), message

    def merge(self, level: Level, message: str) -> None:
        level = Level(level)
        if level > self.level or not self.message:
            self.level, self.message = max(level, self.level), message
        elif level == self.level:
            self.message = f"{self.message}; {message}"

    def add(self, key: str, value: object) -> None:
        self.values.append((key, text(value)))

    def check(self, key: str, value: float, warn: float | None = None,
              error: float | None = None, what: str | None = None) -> None:
        """Add ``key: value`` and merge WARN (``value > warn``) or ERROR (``value > error``)
        with the message ``"<what> <value> > <limit>"``."""
        self.add(key, value)
        what = what or key
        if error is not None and value > error:
            self.merge(ERROR, f"{what} {text(value)} > {text(error)}")
        elif warn is not None and value > warn:
            self.merge(WARN, f"{what} {text(value)} > {text(warn)}")


@dataclass(frozen=True)
class Status:
    """One entry of a ``DiagnosticArray``."""

    name: str
    level: Level
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


class Increase:
    """How much a running total grew since the last call (per key): "3 fallbacks in the last
    second" from a counter that only grows.

    >>> inc = Increase()
    >>> inc(5), inc(5), inc(7)
    (5, 0, 2)
    """

    def __init__(self) -> None:
        self._last: dict[str, float] = {}

    def __call__(self, total: float, key: str = "") -> float:
        grown = total - self._last.get(key, 0)
        self._last[key] = total
        return grown


class Window:
    """Values since the last :meth:`take` (e.g. solve times of the last second).

    >>> w = Window(); w.add(1.0); w.add(3.0)
    >>> w.take()
    (2, 2.0, 3.0)
    >>> w.take()
    (0, nan, nan)
    """

    __slots__ = ("n", "total", "peak")

    def __init__(self) -> None:
        self.n, self.total, self.peak = 0, 0.0, -math.inf

    def add(self, value: float) -> None:
        self.n += 1
        self.total += value
        if value > self.peak:
            self.peak = value

    def take(self) -> tuple[int, float, float]:
        """(count, mean, max) of the values added since the last call (NaN when none)."""
        out = ((self.n, self.total / self.n, self.peak) if self.n
               else (0, math.nan, math.nan))
        self.n, self.total, self.peak = 0, 0.0, -math.inf
        return out


class Updater:
    """A node's diagnostic tasks, run together once per period.

    Parameters
    ----------
    node : str
        The node's name: statuses are named ``"<node>: <task>"``.
    hardware_id : str
        ``hardware_id`` of every status (the vehicle: its namespace without ``/``).
    """

    def __init__(self, node: str, hardware_id: str = "") -> None:
        self.node, self.hardware_id = node, hardware_id
        self._tasks: dict[str, Callable[[TaskStatus], None]] = {}

    @property
    def tasks(self) -> tuple[str, ...]:
        return tuple(self._tasks)

    def add(self, task: str, callback: Callable[[TaskStatus], None]) -> None:
        """Register ``callback(status)`` as task ``task``.

        Raises
        ------
        ValueError
            A task of that name exists already, or the name is empty.
        """
        if not task or task in self._tasks:
            raise ValueError(f"diagnostic task {task!r} of {self.node}: "
                             + ("registered twice" if task else "the name is empty")
                             + f" (registered: {', '.join(self._tasks) or 'none'})")
        self._tasks[task] = callback

    def update(self) -> list[Status]:
        """Run every task; one :class:`Status` each, in registration order.

        A task that raises reports ERROR with the exception (the others still run); a task
        that sets no message reports its level's name (``"OK"``)."""
        out = []
        for task, callback in self._tasks.items():
            status = TaskStatus()
            try:
                callback(status)
            except Exception as exc:   # a broken task must not silence the others
                status = TaskStatus(ERROR, f"task failed: {type(exc).__name__}: {exc}")
            out.append(Status(f"{self.node}: {task}", status.level,
                              status.message or status.level.name, self.hardware_id,
                              tuple(status.values)))
        return out
