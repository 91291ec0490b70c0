"""Console entry point of ``reproduce`` and ``replay``, whose imports (numpy, matplotlib, OSQP,
rclpy) take seconds (30 s of wall time at load 20).

A Ctrl-C or SIGTERM at any moment ends them with ``128 + signum`` (130 / 143), never with a
traceback or by the signal itself: the console-script wrapper colcon installs holds both from its
own first line (setup.py; it imports importlib.metadata and scans the installed distributions
before this module loads), and one it held ends the program here before anything starts; while
the application loads, a signal ends it at once (``os._exit``: nothing has started); from then on both raise
:class:`~quad_mpc.signals.Interrupted` for the whole run, which the CLI turns into the same
exit code after stopping every child. What remains is the interpreter's own start-up (site and
the environment's ``.pth`` files, before any line of the wrapper): a signal there ends the
process by the signal (a shell reports 130 / 143; a SIGINT while a ``.pth`` file runs prints
Python's own "Fatal Python error" instead), and there is no child yet.
"""

from __future__ import annotations

import os
import signal
import sys

# One BLAS thread, as in the node processes (quad_mpc.ros.nodes), set before numpy loads: the
# controller's products are small, and OpenBLAS's sums depend on its thread count, so a run in
# process must use the nodes' count to give the lockstep run's numbers bit for bit.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from quad_mpc.deps import load_main, missing_extra, missing_message  # noqa: E402
from quad_mpc.signals import held_signals  # noqa: E402

__all__ = ["analyze", "campaign", "lockstep_check", "replay", "reproduce"]


#: What SIGINT / SIGTERM do again once the program is done.
DEFAULTS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


def _stop(signum: int, frame) -> None:  # noqa: ARG001 - handler signature
    """A signal while the application loads: exit at once with ``128 + signum``.

    Nothing has started yet (no child process, no bag), so there is nothing to clean up.
    Raising instead is not safe there: an exception raised while importlib runs one of its
    weakref callbacks is printed as "Exception ignored" and the import (and then the whole
    run) went on, exit 0 (seen once in the early-signal campaign at load 7)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:   # interrupted in the middle of a write: what is written stays
            pass
    os._exit(128 + signum)


def _start(prog: str, module: str) -> int:
    got = held_signals()
    if got:                        # already signalled in the wrapper: nothing started
        return 128 + got[0]
    for sig in DEFAULTS:
        signal.signal(sig, _stop)
    try:
        main = load_main(prog, module)
        if isinstance(main, int):        # a missing dependency, already said in one line
            return main
        from quad_mpc.signals import signals_raising

        with signals_raising():      # from here on a signal is an exception the CLI handles
            try:
                return main()
            except KeyboardInterrupt as exc:     # e.g. while the cases are still being built
                return 128 + getattr(exc, "signum", signal.SIGINT)
    finally:
        for sig, handler in DEFAULTS.items():
            signal.signal(sig, handler)


def reproduce() -> int:
    """``reproduce``: the paper's experiments (:mod:`quad_mpc.tools.reproduce`)."""
    return _start("reproduce", "quad_mpc.tools.reproduce.cli")


def _guarded(prog: str, module: str) -> int:
    main = load_main(prog, module)
    if isinstance(main, int):
        return main
    try:
        return main()
    except ModuleNotFoundError as exc:   # an optional feature's package, imported on use
        if missing_extra(exc) is None:
            raise
        print(missing_message(prog, exc), file=sys.stderr)
        return 1


def analyze() -> int:
    """``analyze``: offline analysis of a bag (:mod:`quad_mpc.tools.analyze`)."""
    return _guarded("analyze", "quad_mpc.tools.analyze")


def campaign() -> int:
    """``campaign``: Monte Carlo and tuning campaigns (:mod:`quad_mpc.tools.campaign`)."""
    return _guarded("campaign", "quad_mpc.tools.campaign")


def replay() -> int:
    """``replay``: bags back onto the topics, or regression (:mod:`quad_mpc.ros.replay`)."""
    return _start("replay", "quad_mpc.ros.replay")


def lockstep_check() -> int:
    """``lockstep-check``: a controller against the protocol
    (:mod:`quad_mpc.ros.lockstep_check`)."""
    return _start("lockstep-check", "quad_mpc.ros.lockstep_check")


def controller_bench() -> int:
    """``controller-bench``: controllers over a standard suite
    (:mod:`quad_mpc.tools.controller_bench`)."""
    return _guarded("controller-bench", "quad_mpc.tools.controller_bench.cli")
