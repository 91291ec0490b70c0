"""Classify a run as ``ok``, ``degraded`` or ``lost`` by documented thresholds.

A figure of merit such as the RMSE says how well a run tracked only if the vehicle was still
under control; a flipped vehicle has an RMSE too. :func:`classify` therefore judges every run
first, from its states and inputs (:class:`~quad_mpc.rundata.RunData`, the same for a bag and an
in-process run):

``lost`` (the run's numbers say nothing about tracking) if any of

- the run did not complete (an error, a node exit code, a non-finite state);
- the tilt, arccos(cos(phi) cos(theta)), reached :data:`LOST_TILT_DEG` (the thrust no longer
  has an upward component: the vehicle flipped);
- the 3-D position error exceeded :data:`LOST_ERROR_M` at any sample;
- the 3-D position error at the end of the run exceeds :data:`LOST_FINAL_M`.

``degraded`` (numbers valid, but outside the model the controller was designed on) if any of

- the tilt exceeded :data:`DEGRADED_TILT_DEG`: the MPC uses a model linearized at hover, and
  at 30 degrees cos(tilt) = 0.87 already removes 13 % of the vertical thrust the model assumes;
- the 3-D error at the end exceeds :data:`DEGRADED_FINAL_M`;
- some input sat at a bound during more than :data:`DEGRADED_SATURATION` of the control steps
  (the linear model's prediction no longer holds while an input saturates).

Otherwise ``ok``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from quad_mpc.rundata import RunData

__all__ = ["DEGRADED_FINAL_M", "DEGRADED_SATURATION", "DEGRADED_TILT_DEG", "LEVELS",
           "LOST_ERROR_M", "LOST_FINAL_M", "LOST_TILT_DEG", "Verdict", "classify",
           "thresholds_text"]

#: Verdict levels, best first.
LEVELS = ("ok", "degraded", "lost")

LOST_TILT_DEG = 90.0
LOST_ERROR_M = 10.0
LOST_FINAL_M = 5.0
DEGRADED_TILT_DEG = 30.0
DEGRADED_FINAL_M = 0.5
DEGRADED_SATURATION = 0.2

#: "At a bound" tolerance, fraction of the bound range (as quad_mpc.metrics.control_metrics).
_NEAR = 0.01


@dataclass
class Verdict:
    """Outcome of :func:`classify`.

    Attributes
    ----------
    level : str
        One of :data:`LEVELS`.
    reasons : list of str
        Why the run is not ``ok`` (empty when it is), each naming the threshold.
    max_tilt_deg, max_error_m, final_error_m : float or None
        Largest tilt [deg], largest and final 3-D position error [m] (None if unknown).
    saturation_fraction : float or None
        Fraction of control steps with at least one input at a bound.
    """

    level: str
    reasons: list[str] = field(default_factory=list)
    max_tilt_deg: float | None = None
    max_error_m: float | None = None
    final_error_m: float | None = None
    saturation_fraction: float | None = None

    @property
    def lost(self) -> bool:
        return self.level == "lost"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def thresholds_text() -> str:
    """The thresholds as one markdown paragraph (what the report prints)."""
    return (f"**lost**: the run did not complete, or the tilt reached {LOST_TILT_DEG:g} deg "
            f"(flipped), or the 3-D error exceeded {LOST_ERROR_M:g} m at any time or "
            f"{LOST_FINAL_M:g} m at the end. **degraded**: tilt above {DEGRADED_TILT_DEG:g} deg "
            f"(outside the hover model), final 3-D error above {DEGRADED_FINAL_M:g} m, or an "
            f"input at its bound in more than {DEGRADED_SATURATION * 100:g} % of the control "
            "steps. **ok** otherwise. Lost runs are marked in every table and figure and are "
            "left out of the figures' axis scaling.")


def classify(run: RunData | None, error: str = "", position_error: Any = None) -> Verdict:
    """Judge one run.

    Parameters
    ----------
    run : RunData or None
        The run (None: it produced no data).
    error : str
        Why the run did not complete ("" if it did).
    position_error : array_like, shape (n, 3), optional
        Position minus reference at the evaluated samples [m]; without it the error tests
        are skipped.
    """
    reasons: list[str] = []
    lost: list[str] = []
    if error:
        lost.append(f"did not complete: {error}")
    if run is None or run.states.size == 0:
        lost.append("no state samples")
        return Verdict("lost", lost)
    states = np.asarray(run.states, float)
    v = Verdict("ok")
    if not np.all(np.isfinite(states)):
        lost.append("non-finite state")
        finite = np.all(np.isfinite(states), axis=1)
        states = states[finite]
    if states.size:
        cos_tilt = np.clip(np.cos(states[:, 6]) * np.cos(states[:, 7]), -1.0, 1.0)
        v.max_tilt_deg = float(np.degrees(np.max(np.arccos(cos_tilt))))
        if v.max_tilt_deg >= LOST_TILT_DEG:
            lost.append(f"tilt reached {v.max_tilt_deg:.0f} deg (>= {LOST_TILT_DEG:g}: flipped)")
        elif v.max_tilt_deg > DEGRADED_TILT_DEG:
            reasons.append(f"tilt {v.max_tilt_deg:.0f} deg > {DEGRADED_TILT_DEG:g} deg")
    if position_error is not None:
        e = np.linalg.norm(np.asarray(position_error, float), axis=1)
        if e.size:
            v.max_error_m = float(np.nanmax(e)) if np.any(np.isfinite(e)) else math.inf
            v.final_error_m = float(e[-1]) if np.isfinite(e[-1]) else math.inf
            if v.max_error_m > LOST_ERROR_M:
                lost.append(f"3-D error reached {v.max_error_m:.3g} m (> {LOST_ERROR_M:g} m)")
            if v.final_error_m > LOST_FINAL_M:
                lost.append(f"final 3-D error {v.final_error_m:.3g} m (> {LOST_FINAL_M:g} m)")
            elif v.final_error_m > DEGRADED_FINAL_M:
                reasons.append(f"final 3-D error {v.final_error_m:.3g} m "
                               f"(> {DEGRADED_FINAL_M:g} m)")
    u = np.asarray(run.controls, float)
    if u.ndim == 2 and u.shape[0] and u.shape[1] == 4:
        lo, hi = np.asarray(run.lower, float), np.asarray(run.upper, float)
        span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
        at = (u >= hi - _NEAR * span) | (u <= lo + _NEAR * span)
        v.saturation_fraction = float(np.mean(np.any(at, axis=1)))
        if v.saturation_fraction > DEGRADED_SATURATION:
            reasons.append(f"an input at its bound in {v.saturation_fraction * 100:.0f} % of "
                           f"the steps (> {DEGRADED_SATURATION * 100:g} %)")
    if lost:
        v.level, v.reasons = "lost", lost + reasons
    elif reasons:
        v.level, v.reasons = "degraded", reasons
    return v
