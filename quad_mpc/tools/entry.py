"""Console entry point of ``reproduce``, whose imports (numpy, matplotlib, OSQP) take seconds.

A Ctrl-C or SIGTERM while they load would end the program with a traceback (or kill it outright:
SIGTERM's default action). Here the signals are held while the application is imported; one
that arrived meanwhile ends it with its exit code (``128 + signum``) before it starts anything.
Afterwards both raise :class:`~quad_mpc.ros.process.Interrupted` for the whole run, which the
CLI turns into the same exit code. (A signal before this module runs at all, while the console
script's wrapper still imports ``importlib.metadata``, is Python's default: exit by the signal.)
"""

from __future__ import annotations

import importlib
import signal

__all__ = ["reproduce"]


def _start(module: str) -> int:
    got: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: got.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        main = importlib.import_module(module).main
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if got:
        return 128 + got[0]
    from quad_mpc.ros.process import signals_raising

    with signals_raising():      # from here on a signal is an exception the CLI handles
        try:
            return main()
        except KeyboardInterrupt as exc:     # e.g. while the cases are still being built
            return 128 + getattr(exc, "signum", signal.SIGINT)


def reproduce() -> int:
    """``reproduce``: the paper's experiments (:mod:`quad_mpc.tools.reproduce`)."""
    return _start("quad_mpc.tools.reproduce.cli")
