"""Offline analysis of a run (ROS-free): tracking, step response, controls, solver.

Three steps over one data type, :class:`~quad_mpc.rundata.RunData`:

- :mod:`~quad_mpc.analysis.extract`: bag -> RunData (:func:`extract`);
- :mod:`~quad_mpc.analysis.evaluate`: RunData -> :class:`AnalysisResult` (:func:`evaluate`);
  the in-process loop (:func:`quad_mpc.closed_loop.run`) produces a RunData too, so a run and
  the bag of the same scenario are evaluated by the same code;
- :mod:`~quad_mpc.analysis.report`: AnalysisResult -> text (:func:`format_report`).

:func:`compute` is extraction followed by evaluation. Every key of
:meth:`AnalysisResult.to_json` is documented in docs/bags.md.
"""

from __future__ import annotations

import os

from quad_mpc.analysis.evaluate import (CONSTANT_TOL, JSON_SCHEMA, MODE_NAMES, SETTLE_BAND,
                                        STEP_MIN, AnalysisResult, check_window, evaluate)
from quad_mpc.analysis.extract import TOPICS, bag_vehicles, extract
from quad_mpc.analysis.report import format_report
from quad_mpc.bag import BagReader
from quad_mpc.rundata import ReferenceRevision, RunData, RunSource, StatusLog, reference_at

__all__ = ["AnalysisResult", "CONSTANT_TOL", "JSON_SCHEMA", "MODE_NAMES", "ReferenceRevision",
           "RunData", "RunSource", "SETTLE_BAND", "STEP_MIN", "StatusLog", "TOPICS", "bag_vehicles",
           "compute",
           "evaluate", "extract", "format_report", "reference_at"]


def compute(bag: str | os.PathLike[str] | BagReader, start: float | None = None,
            end: float | None = None, namespace: str | None = None) -> AnalysisResult:
    """Analyse one recorded run (one vehicle of a fleet bag): :func:`evaluate` of
    :func:`extract`.

    Parameters
    ----------
    bag : str, Path or BagReader
        Bag directory or .mcap file (or an open reader).
    start, end : float, optional
        Evaluation window [s] in the ``header.stamp`` time base; default: everything.
    namespace : str, optional
        The vehicle (``uav2`` or ``/uav2``); default: the bag's only one.

    Returns
    -------
    AnalysisResult

    Raises
    ------
    BagError
        The bag cannot be read, or has no usable /quad/state or /quad/reference messages (a
        damaged bag is analysed up to where it is readable; ``truncated`` says so).
    ConfigError
        Bad window (start > end, not finite, no samples in it); no such vehicle, or several
        and none chosen.
    """
    check_window(start, end)  # before reading a possibly large bag
    return evaluate(extract(bag, namespace), start, end)
