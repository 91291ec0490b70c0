"""Waypoints joined by a C2 spline (scipy), and the waypoint YAML file format."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np

from quad_mpc.trajectories.point_list import PointList, parse_point_list
from quad_mpc.trajectories.validation import unknown_keys
from quad_sim.errors import ConfigError

INTERPOLATIONS = ("quintic", "cubic")


@dataclass(frozen=True)
class Waypoints(PointList):
    """Waypoints (times, positions, optional yaws) joined by a C2 spline (scipy).

    ``interpolation = "quintic"`` (default): one interpolating quintic B-spline through all
    waypoints (scipy ``make_interp_spline``, k=5) with zero velocity AND acceleration at the
    first and last waypoint, so it is C4 between the ends and C2 including the holds before
    and after. ``"cubic"``: clamped cubic spline (scipy ``CubicSpline``, bc 'clamped', zero end
    velocities) -- C2 inside, but the acceleration jumps at the two ends. Yaw is splined the
    same way after ``numpy.unwrap``. Waypoint times are relative to t0; the trajectory holds the
    first waypoint before t0 + t_first and the last after t0 + t_last. At a waypoint time it
    returns the waypoint exactly. Splines can overshoot between waypoints: check the limits.

    Spec: ``{"type": "waypoints", "file": "config/waypoints_example.yaml"}`` or
    ``{"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, -1], "yaw": 0}, ...]}``;
    optional keys ``interpolation`` and ``t0`` (override the file's).

    Attributes
    ----------
    times : tuple of float
        Waypoint times relative to t0 [s], >= 0, strictly increasing (at least 2).
    positions : tuple of 3-tuples
        NED waypoint positions [m].
    yaws : tuple of float or None
        Yaw at each waypoint [rad]; None means yaw 0 throughout.
    t0 : float
        Start time [s].
    interpolation : str
        "quintic" or "cubic".
    """

    TYPE: ClassVar[str] = "waypoints"
    LIST_KEY: ClassVar[str] = "waypoints"
    OPTION_KEY: ClassVar[str] = "interpolation"
    interpolation: str = "quintic"

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.times) < 2:
            raise ConfigError(f"waypoints need at least 2 entries, got {len(self.times)}")
        if self.interpolation not in INTERPOLATIONS:
            raise ConfigError(f"interpolation must be one of {list(INTERPOLATIONS)}, got "
                              f"{self.interpolation!r}")
        # scipy.interpolate here, not at import: it costs every process that imports the
        # trajectory package (reference_node) about 0.25 s, and most never build waypoints.
        from scipy.interpolate import CubicSpline, make_interp_spline

        t, p, y = self._arrays()
        y = np.unwrap(y)
        if self.interpolation == "quintic":
            z3 = np.zeros(3)
            ps = make_interp_spline(t, p, k=5, bc_type=([(1, z3), (2, z3)], [(1, z3), (2, z3)]))
            ys = make_interp_spline(t, y, k=5, bc_type=([(1, 0.0), (2, 0.0)],
                                                        [(1, 0.0), (2, 0.0)]))
        else:
            ps = CubicSpline(t, p, bc_type="clamped")
            ys = CubicSpline(t, y, bc_type="clamped")
        object.__setattr__(self, "_splines", (ps, ps.derivative(1), ps.derivative(2),
                                              ys, ys.derivative(1)))
        object.__setattr__(self, "_knots", (t, p, y))

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Time from t0 to the last waypoint [s]."""
        return self.times[-1]

    def _evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, ...]:
        ps, dps, ddps, ys, dys = self._splines  # type: ignore[attr-defined]
        pos = np.array(ps(tau), dtype=float).reshape(-1, 3)
        vel = np.array(dps(tau), dtype=float).reshape(-1, 3)
        acc = np.array(ddps(tau), dtype=float).reshape(-1, 3)
        yaw = np.array(ys(tau), dtype=float).reshape(-1)
        yaw_rate = np.array(dys(tau), dtype=float).reshape(-1)
        # Return the waypoints themselves (not the spline's 1e-16-off value) at their times.
        t, p, y = self._knots  # type: ignore[attr-defined]
        j = np.clip(np.searchsorted(t, tau), 0, t.size - 1)
        hit = t[j] == tau
        pos[hit] = p[j[hit]]
        yaw[hit] = y[j[hit]]
        return pos, vel, acc, yaw, yaw_rate

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any],
                     base_dir: str | os.PathLike | None = None) -> "Waypoints":
        allowed = ["file", "waypoints", "interpolation", "t0"]
        unknown_keys('waypoints', params, allowed)
        if ("file" in params) == ("waypoints" in params):
            raise ConfigError("trajectory type 'waypoints' needs exactly one of 'file' "
                              "(a YAML path) or 'waypoints' (an inline list)")
        data: dict[str, Any] = {}
        if "file" in params:
            data.update(load_waypoints_file(params["file"], base_dir))
        data.update({k: v for k, v in params.items() if k != "file"})
        times, positions, yaws = parse_point_list("waypoints", data["waypoints"])
        return cls(times=times, positions=positions, yaws=yaws, t0=data.get("t0", 0.0),
                   interpolation=data.get("interpolation", "quintic"))


def load_waypoints_file(path: str | os.PathLike,
                        base_dir: str | os.PathLike | None = None) -> dict[str, Any]:
    """Read a waypoint YAML file (see config/waypoints_example.yaml).

    The file holds either a list of ``{t, position[, yaw]}`` mappings or a mapping with a
    ``waypoints`` list and optional ``interpolation`` and ``t0``. A relative ``path`` is taken
    relative to ``base_dir`` when given (e.g. the scenario file's folder), else to the CWD.

    Returns
    -------
    dict
        With key ``waypoints`` and possibly ``interpolation``, ``t0`` (not yet validated).
    """
    import yaml  # local import: only waypoint files need PyYAML

    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"waypoints 'file' must be a path string, got {path!r}")
    p = Path(path)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read waypoint file {str(p)!r}: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"waypoint file {str(p)!r} is not valid YAML: {exc}") from None
    if isinstance(data, list):
        return {"waypoints": data}
    if isinstance(data, Mapping):
        unknown = sorted(set(data) - {"waypoints", "interpolation", "t0"})
        if unknown:
            raise ConfigError(f"waypoint file {str(p)!r} has unknown key(s) {unknown}; "
                              "allowed: ['waypoints', 'interpolation', 't0']")
        if "waypoints" not in data:
            raise ConfigError(f"waypoint file {str(p)!r} lacks the 'waypoints' list")
        return dict(data)
    raise ConfigError(f"waypoint file {str(p)!r} must hold a list of waypoints or a mapping "
                      f"with a 'waypoints' list, got {type(data).__name__}")

