"""Console entry point of ``reproduce``, whose imports (numpy, matplotlib, OSQP) take seconds.

A Ctrl-C or SIGTERM while they load would end the program with a traceback (or kill it outright:
SIGTERM's default action). Here the signals are held while the application is imported; one
that arrived meanwhile ends it with its exit code (``128 + signum``) before it starts anything.
Afterwards both raise :class:`~quad_mpc.ros.process.Interrupted` for the whole run, which the
CLI turns into the same exit code. (A signal before this module runs at all, while the console
script's wrapper still imports ``importlib.metadata``, is Python's default: exit by the signal.)
"""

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


def _start(module: str) -> int:
    got: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: got.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        main = load_main(module.split(".")[-2], module)
    finally:
        for sig, handler in previous.items():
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
    return _start("quad_mpc.tools.reproduce.cli")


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
    return _guarded("replay", "quad_mpc.ros.replay")
