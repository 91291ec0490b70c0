"""The arrays of one run (NED, SI), whichever way it was flown (ROS-free).

A :class:`RunData` comes from a bag (:func:`quad_mpc.analysis.extract.extract`) or from the
in-process loop (:func:`quad_mpc.closed_loop.run`); :func:`quad_mpc.analysis.evaluate.evaluate`
turns either into the same figures, so both paths give bit-identical numbers.

Times. State stamps are integer nanoseconds (``t_ns``), as on the ROS graph; ``t`` is
``t_ns * 1e-9``. A reference revision applies at stamp t if its effective ROS time
``start_ns + effective`` is <= t; among those, the one with the highest ``revision`` (ties: the
later ``order``) is used, evaluated at trajectory time ``(t_ns - start_ns) * 1e-9`` (integer
nanoseconds subtracted first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ReferenceRevision", "RunData", "RunSource", "StatusLog", "reference_at"]


def reference_at(stamps_ns: Any, trajectory: Any, start_time_ns: int = 0) -> np.ndarray:
    """Reference positions at ROS-time stamps, exactly as the analysis evaluates them.

    Parameters
    ----------
    stamps_ns : array_like of int, shape (n,)
        ROS times [ns] (e.g. the ``header.stamp`` of each state).
    trajectory : Trajectory
        E.g. the :class:`~quad_mpc.trajectories.SampledTrajectory` of a reference message.
    start_time_ns : int
        ROS time of trajectory time 0 (the message's ``start_time``) [ns].

    Returns
    -------
    ndarray, shape (n, 3)
        NED positions at trajectory times ``(stamps_ns - start_time_ns) * 1e-9`` [m] (integer
        nanoseconds subtracted first). The bag and the in-process path both use this, so that
        they give bit-identical figures.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return trajectory.sample_many((stamps - np.int64(start_time_ns)) * 1e-9).position


@dataclass
class ReferenceRevision:
    """One usable reference revision (a /quad/reference message, or the in-process reference).

    Attributes
    ----------
    revision : int
        The message's ``revision`` counter.
    order : int
        Position among the reference messages (breaks ties of ``revision``).
    start_ns, effective_ns : int
        ROS time of trajectory time 0 and from which the revision applies [ns].
    name : str
        The trajectory's name ("" if the message gave none).
    trajectory : Trajectory
        The sampled trajectory (``sample_many``).
    """

    revision: int
    order: int
    start_ns: int
    effective_ns: int
    name: str
    trajectory: Any


@dataclass
class StatusLog:
    """The controller's report of every step (quad_msgs/MpcStatus on the ROS graph).

    Entries keep the order they were recorded in (not sorted by stamp). Fields the source did
    not record are None (the in-process loop records status, solve time, fallback and step
    time only).

    Attributes
    ----------
    t : ndarray, shape (m,)
        Stamp of the measurement each step answers [s].
    solver_status : list of str, length m
        Bag: OSQP's status string ("none" if not solved); in process: the
        :class:`quad_mpc.mpc.MpcStatus` name.
    solve_time : ndarray, shape (m,)
        Solve time [s]; a bag may hold invalid (non-finite or negative) values.
    fallback : ndarray of bool, shape (m,)
    mode : ndarray of int, shape (m,), optional
        quad_msgs/MpcStatus ``mode`` (MODE_* constants).
    clipped : ndarray of bool, shape (m,), optional
    step_time : ndarray, shape (m,), optional
        Time of the whole controller step [s].
    iterations : ndarray of int, shape (m,), optional
    totals : dict of str to int, optional
        ``solver_failures``, ``fallbacks``, ``rejected_inputs`` of the last entry.
    """

    t: np.ndarray
    solver_status: list[str]
    solve_time: np.ndarray
    fallback: np.ndarray
    mode: np.ndarray | None = None
    clipped: np.ndarray | None = None
    step_time: np.ndarray | None = None
    iterations: np.ndarray | None = None
    totals: dict[str, int] | None = None

    def __len__(self) -> int:
        return int(self.t.size)


@dataclass
class RunSource:
    """Where a run's data came from (the ``bag`` section of the analysis report).

    Attributes
    ----------
    path : str
        Bag path ("" in process).
    truncated : bool
        The bag was damaged; only its readable part is in the data.
    counts : dict of str to int
        Messages per topic.
    library : str
        What read the data (the bag reader's library, or "closed_loop").
    namespace : str
        The vehicle's namespace in the bag (e.g. ``/quad``, ``/uav2``; "" in process).
    """

    path: str = ""
    truncated: bool = False
    counts: dict[str, int] = field(default_factory=dict)
    library: str = ""
    namespace: str = ""


@dataclass
class RunData:
    """Arrays of one run (NED, SI).

    Attributes
    ----------
    t_ns : ndarray of int64, shape (n,)
        State stamps [ns], strictly increasing.
    states : ndarray, shape (n, 12)
        True state at those stamps (position, velocity, Euler angles, body rates).
    control_t : ndarray, shape (k,)
        Control instants [s], strictly increasing.
    controls : ndarray, shape (k, 4)
        u1..u4 (N, N, N, N m).
    status : StatusLog or None
        Controller report per step (None: none recorded).
    references : list of ReferenceRevision
        Usable reference revisions, in recorded order.
    vehicle : VehicleParams
        The vehicle of the run (its hover thrust is the control-effort origin).
    lower, upper : ndarray, shape (4,)
        Input bounds for the constraint figures; ``bounds_source`` says where they came from.
    bounds_source : str
        "run_config", "vehicle" or "paper".
    config : dict of str to str
        The run configuration (a bag's ``run_config`` metadata record).
    warnings : list of str
        Damage and data problems met while collecting the data.
    error : str
        Non-empty if the run ended early (e.g. the vehicle left the model's validity).
    wall_time : float
        Wall-clock duration of the run [s] (a bag: its log-time span).
    source : RunSource
    reference_messages : int
        Reference messages seen, usable or not.
    control_messages : int
        Control inputs seen, before dropping invalid ones.
    scenario : Scenario, optional
        The scenario flown (in process).
    """

    t_ns: np.ndarray
    states: np.ndarray
    control_t: np.ndarray
    controls: np.ndarray
    status: StatusLog | None
    references: list[ReferenceRevision]
    vehicle: Any
    lower: np.ndarray
    upper: np.ndarray
    bounds_source: str = "vehicle"
    config: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    error: str = ""
    wall_time: float = 0.0
    source: RunSource = field(default_factory=RunSource)
    reference_messages: int = 0
    control_messages: int = 0
    scenario: Any = None

    @property
    def t(self) -> np.ndarray:
        """State times [s], shape (n,)."""
        return self.t_ns * 1e-9

    @property
    def reference(self) -> Any:
        """The trajectory of the highest-ranked revision (the only one in process)."""
        return max(self.references, key=lambda r: (r.revision, r.order)).trajectory

    def evaluate_reference(self, t_ns: np.ndarray | None = None
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Reference position at each stamp and the index of the revision used (-1: none).

        Parameters
        ----------
        t_ns : ndarray of int64, shape (n,), optional
            Stamps [ns]; default the state stamps.

        Returns
        -------
        reference : ndarray, shape (n, 3)
            NED reference position [m] (nan where no revision applies).
        active : ndarray of intp, shape (n,)
            Index into ``references`` of the revision applied (-1: none).
        """
        t_ns = self.t_ns if t_ns is None else t_ns
        revisions = self.references
        active = np.full(t_ns.size, -1, dtype=np.intp)
        ranked = sorted(range(len(revisions)),
                        key=lambda i: (revisions[i].revision, revisions[i].order))
        for i in ranked:  # ascending: the highest-ranked effective revision is assigned last
            active[t_ns >= revisions[i].effective_ns] = i
        reference = np.full((t_ns.size, 3), np.nan)
        for i in np.unique(active[active >= 0]):
            sel = active == i
            reference[sel] = reference_at(t_ns[sel], revisions[i].trajectory,
                                          revisions[i].start_ns)
        return reference, active

    def reference_positions(self) -> np.ndarray:
        """The reference at each state time, shape (n, 3), as the analysis evaluates it."""
        return self.evaluate_reference()[0]
