"""What a node waiting to start still misses, said while it waits and, past a timeout, as the
reason it gives up (ROS-free).

``sim_node`` starts a run only once every start condition holds (a confirmed controller, its
subscriptions, ``min_state_subscribers`` readers, ...). A condition that never comes (a recorder
that refused its output directory and exited) would otherwise leave it waiting without a word
about what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GraphCounts", "StartConditions", "StartWait"]


class StartWait:
    """Reports the missing start conditions every ``report_period`` and times out.

    Parameters
    ----------
    timeout : float
        Wall time [s] to wait from the first call; 0 = forever.
    report_period : float
        Wall time [s] between two reports of what is missing (the first comes after one
        period, so a start that only needs discovery says nothing).

    Examples
    --------
    >>> wait = StartWait(timeout=10.0, report_period=2.0)
    >>> wait.update(["a subscriber of /quad/state"], now=0.0)
    (None, False)
    >>> wait.update(["a subscriber of /quad/state"], now=2.5)
    ('waiting 2.5 s to start, missing: a subscriber of /quad/state', False)
    >>> wait.update(["a subscriber of /quad/state"], now=10.0)[1]
    True
    >>> held = StartWait(delay=1.0)
    >>> held.held(True, now=0.0), held.held(True, now=1.0)
    (False, True)
    """

    def __init__(self, timeout: float = 0.0, report_period: float = 5.0,
                 delay: float = 0.0) -> None:
        if timeout < 0 or report_period <= 0 or delay < 0:
            raise ValueError(f"timeout ({timeout} s) must be >= 0, report_period "
                             f"({report_period} s) > 0 and delay ({delay} s) >= 0")
        self.timeout, self.report_period, self.delay = timeout, report_period, delay
        self.since: float | None = None
        self.reported = 0.0
        self.ready_since: float | None = None

    def held(self, ready: bool, now: float) -> bool:
        """The conditions hold (``ready``) and have held for ``delay`` [s] without a break
        (``start_delay``: let late readers be discovered too)."""
        if not ready:
            self.ready_since = None
            return False
        if self.ready_since is None:
            self.ready_since = now
        return now - self.ready_since >= self.delay

    def update(self, missing: list[str], now: float) -> tuple[str | None, bool]:
        """One check of the start conditions.

        Parameters
        ----------
        missing : list of str
            The conditions that do not hold yet, each a noun phrase (empty: ready).
        now : float
            Monotonic wall time [s].

        Returns
        -------
        message : str or None
            What to log now: the missing conditions, or the reason for giving up.
        timed_out : bool
            ``timeout`` passed with conditions still missing: the node should give up.
        """
        if self.since is None:
            self.since = now
        if not missing:
            return None, False
        waited = now - self.since
        what = "; ".join(missing)
        if self.timeout and waited >= self.timeout:
            return (f"gave up after {waited:.1f} s (start_timeout) waiting to start, "
                    f"missing: {what}"), True
        if waited - self.reported >= self.report_period:
            self.reported = waited
            return f"waiting {waited:.1f} s to start, missing: {what}", False
        return None, False


@dataclass(frozen=True)
class GraphCounts:
    """What a simulator sees of the graph before a run (counted by the node).

    state_readers, measurement_readers : int
        Subscriptions matched with its state and measurement publishers.
    control_writers, control_readers : int
        Publishers and subscriptions of the control topic in the graph.
    confirmed : bool
        A controller confirmed the announced configuration.
    controller_subscribed : bool
        That controller's measurement subscription is in the graph.
    """

    state_readers: int
    measurement_readers: int = 0
    control_writers: int = 0
    control_readers: int = 0
    confirmed: bool = False
    controller_subscribed: bool = False


class StartConditions:
    """The conditions for starting a simulator run, named for the log when they do not hold.

    Lockstep adds the start handshake: the controller confirmed the announced configuration
    (which it only does once it holds a reference), and its own measurement subscription is
    matched (a recorder alone also subscribes to the measurement, and starting without the
    controller would lose t = 0). The control topic must have as many readers as the
    measurement (the simulator in the controller's place, and the same recorders): a
    recorder whose control subscription is not yet discovered would miss the first
    commands. That is the simulator's view of the graph; the controller confirms only once
    its own control publisher is matched with as many (``control_readers`` in the run
    configuration), since a reader discovered here may not be matched there yet.

    Parameters
    ----------
    lockstep : bool
        Lockstep mode (else realtime: only the state readers count).
    min_state_readers, min_measurement_readers : int
        ``min_state_subscribers``, ``min_measurement_subscribers``.
    state_topic, measurement_topic, control_topic : str
        The topics' names as the log names them.

    Examples
    --------
    >>> c = StartConditions(lockstep=False, min_state_readers=1, min_measurement_readers=0,
    ...                     state_topic="/quad/state", measurement_topic="/quad/measurement",
    ...                     control_topic="quad/control")
    >>> c.missing(GraphCounts(state_readers=1)), len(c.missing(GraphCounts(state_readers=0)))
    ([], 1)
    """

    def __init__(self, *, lockstep: bool, min_state_readers: int, min_measurement_readers: int,
                 state_topic: str, measurement_topic: str, control_topic: str) -> None:
        self.lockstep = lockstep
        self.min_state, self.min_meas = min_state_readers, min_measurement_readers
        self.state_topic, self.meas_topic = state_topic, measurement_topic
        self.control_topic = control_topic

    def missing(self, graph: GraphCounts, controller_node: str | None = None) -> list[str]:
        """The start conditions that do not hold in ``graph`` (empty: ready)."""
        missing = []
        have = graph.state_readers
        if have < self.min_state:
            missing.append(f"{self.min_state} subscriber(s) of {self.state_topic} "
                           f"(min_state_subscribers; have {have}: is the recorder running?)")
        if not self.lockstep:
            return missing
        if not graph.confirmed:
            missing.append("a controller's confirmation of the configuration (mpc_node "
                           "holding a reference)")
        elif not graph.controller_subscribed:
            missing.append(f"the subscription of {controller_node} to the measurement")
        have = graph.measurement_readers
        if have < self.min_meas:
            missing.append(f"{self.min_meas} subscriber(s) of {self.meas_topic} "
                           f"(min_measurement_subscribers; have {have})")
        if graph.control_writers == 0:
            missing.append(f"a publisher of {self.control_topic}")
        have = graph.control_readers
        if have < self.min_meas:
            missing.append(f"{self.min_meas} subscriber(s) of {self.control_topic} "
                           f"(have {have})")
        return missing
