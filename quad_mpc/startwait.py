"""What a node waiting to start still misses, said while it waits and, past a timeout, as the
reason it gives up (ROS-free).

``sim_node`` starts a run only once every start condition holds (a confirmed controller, its
subscriptions, ``min_state_subscribers`` readers, ...). A condition that never comes (a recorder
that refused its output directory and exited) would otherwise leave it waiting without a word
about what is missing.
"""

from __future__ import annotations

__all__ = ["StartWait"]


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
    """

    def __init__(self, timeout: float = 0.0, report_period: float = 5.0) -> None:
        if timeout < 0 or report_period <= 0:
            raise ValueError(f"timeout ({timeout} s) must be >= 0 and report_period "
                             f"({report_period} s) > 0")
        self.timeout, self.report_period = timeout, report_period
        self.since: float | None = None
        self.reported = 0.0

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
