"""Time-stamped point lists (setpoint sequences, waypoints): parsing, checks, common fields."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from quad_mpc.trajectories.base import Trajectory
from quad_mpc.trajectories.validation import real, vector
from quad_sim.errors import ConfigError


def parse_point_list(kind: str, entries: Any) -> tuple[tuple[float, ...],
                                                       tuple[tuple[float, ...], ...],
                                                       tuple[float, ...] | None]:
    """Parse [{"t": .., "position": [..], "yaw": ..}, ...] into (times, positions, yaws)."""
    if isinstance(entries, (str, bytes, Mapping)) or not isinstance(entries, Sequence):
        raise ConfigError(f"{kind} must be a list of mappings with keys t, position[, yaw]; "
                          f"got {type(entries).__name__}")
    if len(entries) == 0:
        raise ConfigError(f"{kind} must not be empty")
    times, positions, yaws = [], [], []
    for i, e in enumerate(entries):
        if not isinstance(e, Mapping):
            raise ConfigError(f"{kind}[{i}] must be a mapping with keys t, position[, yaw]; "
                              f"got {e!r}")
        unknown = sorted(set(e) - {"t", "position", "yaw"})
        if unknown:
            raise ConfigError(f"{kind}[{i}] has unknown key(s) {unknown}; allowed: "
                              "['t', 'position', 'yaw']")
        for key in ("t", "position"):
            if key not in e:
                raise ConfigError(f"{kind}[{i}] lacks the required key {key!r}")
        times.append(real(f"{kind}[{i}].t", e["t"]))
        positions.append(vector(f"{kind}[{i}].position", e["position"], 3))
        yaws.append(real(f"{kind}[{i}].yaw", e["yaw"]) if "yaw" in e else None)
    given = [y is not None for y in yaws]
    if any(given) and not all(given):
        missing = [i for i, g in enumerate(given) if not g]
        raise ConfigError(f"{kind}: give a yaw for every entry or for none; entries {missing} "
                          "lack one")
    return tuple(times), tuple(positions), (tuple(yaws) if all(given) else None)


def check_times(kind: str, times: Sequence[float]) -> None:
    """Refuse point times [s] that are negative (they are relative to t0) or not increasing."""
    if times[0] < 0.0:
        raise ConfigError(f"{kind} times are relative to t0 and must be >= 0; the first is "
                          f"{times[0]}")
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ConfigError(f"{kind} times must be strictly increasing; entry {i} has "
                              f"t={times[i]} <= previous t={times[i - 1]}")


@dataclass(frozen=True)
class PointList(Trajectory):
    """Shared fields of the time-stamped point lists (times relative to t0)."""

    times: tuple[float, ...] = (0.0,)
    positions: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, -1.0),)
    yaws: tuple[float, ...] | None = None
    t0: float = 0.0
    LIST_KEY: ClassVar[str] = "points"
    """Spec key of the point list (and the name in error messages)."""
    OPTION_KEY: ClassVar[str] = ""
    """The subclass's one further spec field (after ``t0``, before the list)."""

    def __post_init__(self) -> None:
        kind = self.LIST_KEY
        if isinstance(self.times, (str, bytes)) or not hasattr(self.times, "__len__"):
            raise ConfigError(f"{kind} times must be a sequence of numbers")
        times = tuple(real(f"{kind} times[{i}]", v) for i, v in enumerate(self.times))
        if not times:
            raise ConfigError(f"{kind} must not be empty")
        if isinstance(self.positions, (str, bytes)) or not hasattr(self.positions, "__len__"):
            raise ConfigError(f"{kind} positions must be a sequence of 3-vectors")
        if len(self.positions) != len(times):
            raise ConfigError(f"{kind}: {len(times)} times but {len(self.positions)} positions")
        positions = tuple(vector(f"{kind} positions[{i}]", p, 3)
                          for i, p in enumerate(self.positions))
        yaws = None
        if self.yaws is not None:
            if isinstance(self.yaws, (str, bytes)) or not hasattr(self.yaws, "__len__"):
                raise ConfigError(f"{kind} yaws must be a sequence of numbers or None")
            if len(self.yaws) != len(times):
                raise ConfigError(f"{kind}: {len(times)} times but {len(self.yaws)} yaws")
            yaws = tuple(real(f"{kind} yaws[{i}]", v) for i, v in enumerate(self.yaws))
        check_times(kind, times)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "yaws", yaws)
        object.__setattr__(self, "t0", real("t0", self.t0))

    def _window(self) -> tuple[float, float]:
        return self.times[0], self.duration

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.positions, dtype=float).reshape(-1, 3)
        y = np.zeros(t.size) if self.yaws is None else np.asarray(self.yaws, dtype=float)
        return t, p, y

    def to_spec(self) -> dict[str, Any]:
        """``{type, t0, <OPTION_KEY>, <LIST_KEY>: [{t, position[, yaw]}, ...]}``."""
        return {"type": self.TYPE, "t0": self.t0, self.OPTION_KEY: getattr(self, self.OPTION_KEY),
                self.LIST_KEY: self._list_spec()}

    def _list_spec(self) -> list[dict[str, Any]]:
        out = []
        for i, (t, p) in enumerate(zip(self.times, self.positions)):
            e: dict[str, Any] = {"t": t, "position": list(p)}
            if self.yaws is not None:
                e["yaw"] = self.yaws[i]
            out.append(e)
        return out

