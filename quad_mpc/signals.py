"""SIGINT and SIGTERM (Ctrl-C, ``kill``), handled one way in every program of the project.

* :func:`signals_raising`: while a block runs, they raise :class:`Interrupted` in the main
  thread (the orchestrators: ``reproduce``, ``replay``, ``campaign``, ``launch``);
* :func:`signals_deferred`: while a block runs, they are held and listed (starting or stopping
  children, which a second Ctrl-C must not cut in half);
* :func:`signals_set`: they set an event, taken by one thread (a node process: its executor
  polls the event);
* :func:`held_signals`: those the console-script wrapper held before anything was imported
  (the ``_Held`` block setup.py writes into the wrappers of ``reproduce`` and ``replay``).

A program that ends on one exits with ``128 + signum``. Plain Python (the standard library
only), so every entry point can load it first.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator

#: The signals that stop an orchestrator (Ctrl-C, ``kill``).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (``signum`` says which); exit code ``128 + signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def _raise_interrupted(signum: int, frame: Any) -> None:  # noqa: ARG001 - handler signature
    raise Interrupted(signum)


@contextlib.contextmanager
def signals_raising() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread while the block runs
    (SIGTERM's default would end the process without running any ``finally``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        signal.signal(sig, _raise_interrupted)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def signals_deferred() -> Iterator[list[int]]:
    """Hold SIGINT/SIGTERM while the block runs; yields the list of those that arrived.

    For what must not be cut in half by a (second) Ctrl-C: starting a child (or it is never
    stopped) and stopping them all (or some are left running). The caller decides what a
    signal that arrived means afterwards. Only the main thread can handle signals; elsewhere
    this does nothing.
    """
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def signals_set(stop: threading.Event) -> None:
    """SIGINT/SIGTERM set ``stop``: blocked in every thread and taken by one waiting thread.

    OSQP swaps in its own SIGINT handler during a solve, so a signal delivered to a thread
    while it is installed would be swallowed and the node would keep running (the entry points
    block the signals before rclpy starts any thread; done again here for other callers). The
    Python handlers are a second line for threads started with the signals unblocked (anything
    imported before the mask): they set the same event instead of killing the process.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, frame: stop.set())
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)

    def _wait_for_stop() -> None:
        signal.sigwait(STOP_SIGNALS)
        stop.set()

    threading.Thread(target=_wait_for_stop, name="stop-signals", daemon=True).start()


def held_signals() -> list[int]:
    """The signals the console-script wrapper held before this module loaded (setup.py's
    ``_Held``: a list that is its own handler), or a new empty list."""
    handler = signal.getsignal(signal.SIGINT)
    return handler if isinstance(handler, list) else []


__all__ = ["Interrupted", "STOP_SIGNALS", "held_signals", "signals_deferred",
           "signals_raising", "signals_set"]
