"""``analyze``: figures of a recorded run from its bag (ROS-free).

Usage::

    analyze BAG [--namespace NAME] [--json] [--json-out FILE] [--plots DIR] [--start S]
            [--end S]

Prints tables of tracking RMSE (per axis, normalized both ways), step response, control effort
and constraint usage and solver statistics (see docs/bags.md). ``--json`` prints the JSON report
instead; ``--json-out`` also writes it to a file; ``--plots`` writes PNG figures.

The vehicles of a bag are found by their topics (``<namespace>/state``: ``/quad`` for a single
vehicle, one namespace per vehicle of a fleet). A bag of one vehicle gives its report; a fleet
bag gives one per vehicle (text: one block each, headed ``vehicle /uav1``; JSON: ``{"vehicles":
{"/uav1": report, ...}}``; plots in ``DIR/<vehicle>/``); ``--namespace uav2`` picks one vehicle
and reports it as a single one.

A bag its recorder never closed (killed: no metadata.yaml) is first reindexed in place, as
``python -m quad_mpc.bag reindex`` does, and a note on stderr says so.

A damaged or truncated bag is refused (exit 2) with a line saying how much of it is readable;
``--readable-part`` analyses that part instead (exit 0, the same line as a warning).

Exit codes: 0 success, 1 an output could not be written or an unexpected error, 2 unusable
input (missing file, not MCAP, damaged or truncated without ``--readable-part``, no state or
reference topic of a vehicle, no such vehicle, bad options), 130 interrupted. In a fleet bag,
the vehicles that can be analysed are reported even when another cannot (exit 2).
Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Sequence

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's default code)
        self.print_usage(sys.stderr)
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="analyze", description="Tracking, control and solver figures of a "
                     "recorded quad_mpc run (rosbag2 MCAP bag).")
    parser.add_argument("bag", help="bag directory or .mcap file")
    parser.add_argument("--namespace", metavar="NAME",
                        help="the vehicle to analyse (e.g. uav2 or /uav2); default: every "
                        "vehicle of the bag")
    parser.add_argument("--json", action="store_true", help="print the JSON report on stdout")
    parser.add_argument("--json-out", metavar="FILE", help="also write the JSON report here")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into this directory")
    parser.add_argument("--start", type=_seconds, metavar="S",
                        help="window start [s] (header.stamp time base)")
    parser.add_argument("--end", type=_seconds, metavar="S",
                        help="window end [s] (header.stamp time base)")
    parser.add_argument("--readable-part", action="store_true",
                        help="analyse a damaged or truncated bag up to where it is readable "
                        "(without it such a bag is refused, exit 2)")
    return parser


def write_plots(result, directory: str | os.PathLike[str]) -> list[Path]:
    """The figures of a result: 3-D path, per-axis tracking, controls, solve times."""
    from quad_mpc import plots

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = [plots.plot_trajectory_3d(result.position, result.reference,
                                        out / "trajectory_3d.png"),
               plots.plot_tracking(result.t, result.position, result.reference,
                                   out / "tracking.png")]
    if result.control_t.size:
        written.append(plots.plot_controls(result.control_t, result.control_u, result.lower,
                                           result.upper, out / "controls.png"))
    if result.solve_times.size:
        budget = None
        period = result.data["run_config"].get("control_period")
        try:
            budget = float(period) if period is not None else None
            if budget is not None and not (math.isfinite(budget) and budget > 0):
                budget = None
        except ValueError:
            budget = None
        written.append(plots.plot_solve_times(result.solve_times, out / "solve_times.png",
                                              budget=budget))
    return written


def _err(text: str) -> None:
    print(f"analyze: {' '.join(str(text).split())}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``analyze``; returns the exit code."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `analyze BAG | head`
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the final flush
        except OSError:
            pass
        return EXIT_FAILED


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as exc:
        _err(exc)
        return EXIT_BAD_INPUT
    except SystemExit as exc:  # --help
        return int(exc.code or 0)

    from quad_mpc.analysis import bag_vehicles, check_window, compute, format_report
    from quad_mpc.bag import BagError, BagReader, check_complete, reindex_if_unclosed
    from quad_sim.errors import QuadError

    results: dict[str, object] = {}
    status = EXIT_OK
    try:
        note = reindex_if_unclosed(args.bag)
        if note:
            _err(f"note: {note}")
        check_window(args.start, args.end)   # before reading a possibly large bag
        reader = BagReader(args.bag)          # read once (a damaged bag is scanned slowly)
        damaged = check_complete(reader, args.readable_part)   # BagError: refused
        if damaged:
            _err(f"warning: {damaged}")
        found = [args.namespace] if args.namespace is not None else bag_vehicles(reader)
        for ns in found or [None]:
            try:
                results[ns] = compute(reader, start=args.start, end=args.end, namespace=ns)
            except (BagError, QuadError) as exc:
                if len(found) < 2:
                    raise
                _err(f"vehicle {ns}: {exc}")
                status = EXIT_BAD_INPUT
        if not results:
            return EXIT_BAD_INPUT
    except (BagError, QuadError) as exc:
        _err(exc)
        return EXIT_BAD_INPUT
    except MemoryError:
        _err(f"out of memory analysing {args.bag}")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - promise: no traceback; say what broke
        _err(f"internal error analysing {args.bag}: {type(exc).__name__}: {exc}")
        return EXIT_FAILED

    fleet = len(results) > 1
    for ns, result in results.items():
        for warning in result.warnings:
            _err(f"warning: {ns}: {warning}" if fleet else f"warning: {warning}")
    if fleet:
        report = {"vehicles": {ns: r.to_json() for ns, r in results.items()}}
    else:
        (result,) = results.values()
        report = result.to_json()
    if args.json:
        print(json.dumps(report, indent=2))
    elif fleet:
        print("\n\n".join(f"vehicle {ns}\n{format_report(r)}" for ns, r in results.items()))
    else:
        print(format_report(result))
    if args.json_out:
        try:
            Path(args.json_out).write_text(json.dumps(report, indent=2) + "\n",
                                           encoding="utf-8")
        except OSError as exc:
            _err(f"cannot write {args.json_out}: {exc.strerror or exc}")
            status = status or EXIT_FAILED
    if args.plots:
        try:
            for ns, result in results.items():
                where = Path(args.plots) / ns.strip("/") if fleet else args.plots
                for path in write_plots(result, where):
                    if not args.json:
                        print(f"wrote {path}")
        except OSError as exc:
            _err(f"cannot write plots to {args.plots}: {exc.strerror or exc}")
            status = status or EXIT_FAILED
        except Exception as exc:  # noqa: BLE001 - plotting must not end in a traceback
            _err(f"plotting failed: {type(exc).__name__}: {exc}")
            status = status or EXIT_FAILED
    return status


if __name__ == "__main__":
    sys.exit(main())
