"""Console entry point of ``reproduce`` and ``replay``, whose imports (numpy, matplotlib, OSQP,
rclpy) take seconds.

A Ctrl-C or SIGTERM while they load would end the program with a traceback (or kill it outright:
SIGTERM's default action). So the signals are held while the application is imported; one that
arrived meanwhile ends it with its exit code (``128 + signum``) before it starts anything.
Afterwards both raise :class:`~quad_mpc.ros.process.Interrupted` for the whole run, which the
CLI turns into the same exit code. The console-script wrapper colcon installs holds them from
its own first line already (setup.py: it imports importlib.metadata and scans the installed
distributions before this module loads); what it held is taken over here. What remains is the
interpreter's own start-up (site and the environment's ``.pth`` files, before any line of the
wrapper): a signal there ends the process by the signal (a shell reports 130 / 143; a SIGINT
while a ``.pth`` file runs prints Python's own "Fatal Python error" instead), and it has no
child yet."""

from __future__ import annotations

import os
import signal

# One BLAS thread, as in the node processes (quad_mpc.ros.nodes), set before numpy loads: the
# controller's products are small, and OpenBLAS's sums depend on its thread count, so a run in
# process must use the nodes' count to give the lockstep run's numbers bit for bit.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from quad_mpc.deps import load_main  # noqa: E402

__all__ = ["analyze", "campaign", "replay", "reproduce"]


#: What SIGINT / SIGTERM do again once the application is loaded (and outside its run).
DEFAULTS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


def held_signals() -> list[int]:
    """The signals the console-script wrapper held before this module loaded (setup.py's
    ``_Held``: a list that is its own handler), or a new empty list."""
    handler = signal.getsignal(signal.SIGINT)
    return handler if isinstance(handler, list) else []


def _start(prog: str, module: str) -> int:
    got = held_signals()
    for sig in DEFAULTS:
        signal.signal(sig, lambda signum, frame: got.append(signum))
    try:
        main = load_main(prog, module)
    finally:
        for sig, handler in DEFAULTS.items():
            signal.signal(sig, handler)
    if got:
        return 128 + got[0]
    if isinstance(main, int):        # a missing dependency, already said in one line
        return main
    from quad_mpc.ros.process import signals_raising

    with signals_raising():      # from here on a signal is an exception the CLI handles
        try:
            return main()
        except KeyboardInterrupt as exc:     # e.g. while the cases are still being built
            return 128 + getattr(exc, "signum", signal.SIGINT)


def reproduce() -> int:
    """``reproduce``: the paper's experiments (:mod:`quad_mpc.tools.reproduce`)."""
    return _start("reproduce", "quad_mpc.tools.reproduce.cli")


def _guarded(prog: str, module: str) -> int:
    main = load_main(prog, module)
    return main if isinstance(main, int) else main()


def analyze() -> int:
    """``analyze``: offline analysis of a bag (:mod:`quad_mpc.tools.analyze`)."""
    return _guarded("analyze", "quad_mpc.tools.analyze")


def campaign() -> int:
    """``campaign``: Monte Carlo and tuning campaigns (:mod:`quad_mpc.tools.campaign`)."""
    return _guarded("campaign", "quad_mpc.tools.campaign")


def replay() -> int:
    """``replay``: bags back onto the topics, or regression (:mod:`quad_mpc.ros.replay`)."""
    return _start("replay", "quad_mpc.ros.replay")
