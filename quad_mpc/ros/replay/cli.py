"""The ``replay`` command line (see :mod:`quad_mpc.ros.replay`)."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from typing import Sequence

from quad_mpc.ros.replay.common import BadInput, EXIT_BAD_INPUT, EXIT_DIFFERENT, Interrupted, PROG, Runtime, UsageError, err, read_bag
from quad_mpc.ros.replay.play import play
from quad_mpc.ros.replay.regression import regression


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's code)
        self.print_usage(sys.stderr)
        raise UsageError(message)


def _number(kind: str, positive: bool = False, nonneg: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{kind} must be finite, got {text!r}")
        if positive and value <= 0.0:
            raise argparse.ArgumentTypeError(f"{kind} must be > 0, got {text!r}")
        if nonneg and value < 0.0:
            raise argparse.ArgumentTypeError(f"{kind} must be >= 0, got {text!r}")
        return value
    parse.__name__ = kind
    return parse


def _remap(text: str) -> tuple[str, str]:
    old, sep, new = text.partition(":=")
    if not sep or not old.startswith("/") or not new.startswith("/"):
        raise argparse.ArgumentTypeError(f"remap must be /old:=/new (absolute names), got "
                                         f"{text!r}")
    return old, new


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Play a rosbag2 MCAP bag back onto its topics "
                     "with the recorded timing, or (--regression) re-run mpc_node on the "
                     "recorded measurements and compare its controls with the recorded ones.",
                     epilog="ROS arguments go after --ros-args. Exit codes: 0 ok, 1 regression "
                     "differences, 2 bad input, 130 interrupted.")
    parser.add_argument("bag", help="bag directory or .mcap file")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=_number("rate", positive=True), default=1.0,
                       help="playback speed relative to the log times (quad_mpc bags: "
                       "simulated time; default 1.0 = the run's real pace)")
    speed.add_argument("--fast", action="store_true", help="publish as fast as possible")
    parser.add_argument("--clock", type=_number("clock rate", positive=True), nargs="?",
                        const=40.0, default=None, metavar="HZ",
                        help="publish /clock from the log times (default 40 Hz, and before "
                        "every message with --fast), unless /clock is replayed from the bag")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="replay only these recorded topics")
    parser.add_argument("--namespace", metavar="NAME",
                        help="a fleet bag's vehicle (e.g. uav2): playback replays its topics "
                        "and /clock only; regression checks its controller only (default: "
                        "every vehicle, one after the other)")
    parser.add_argument("--remap", nargs="+", type=_remap, default=[], metavar="OLD:=NEW",
                        help="publish recorded topic OLD on NEW")
    parser.add_argument("--start", type=_number("start offset", nonneg=True), default=0.0,
                        metavar="S", help="skip the first S seconds (log time) of the bag")
    parser.add_argument("--loop", action="store_true", help="repeat until interrupted")
    parser.add_argument("--delay", type=_number("delay", nonneg=True), default=0.0,
                        metavar="S", help="wall seconds to wait before the first message")
    parser.add_argument("--ack-timeout", type=_number("timeout", nonneg=True), default=1.0,
                        metavar="S", help="at the end, wait up to S seconds in total for the "
                        "subscribers to acknowledge the last messages (default 1.0)")
    parser.add_argument("--wait-for-subscribers", type=_number("timeout", nonneg=True),
                        default=None, metavar="S",
                        help="wait up to S seconds until every topic has a subscriber")
    parser.add_argument("--readable-part", action="store_true",
                        help="use a damaged or truncated bag up to where it is readable "
                        "(without it such a bag is refused, exit 2)")
    reg = parser.add_argument_group("regression mode")
    reg.add_argument("--regression", action="store_true",
                     help="re-run a fresh mpc_node on the recorded inputs and compare")
    reg.add_argument("--tolerance", type=_number("tolerance"), default=0.0,
                     help="largest accepted |u_fresh - u_recorded| per channel (default 0: "
                     "bit-identical)")
    reg.add_argument("--step-timeout", type=_number("step timeout", positive=True),
                     default=5.0, metavar="S", help="wall seconds to wait for each answer")
    reg.add_argument("--startup-timeout", type=_number("startup timeout", positive=True),
                     default=30.0, metavar="S",
                     help="wall seconds to wait for the fresh mpc_node to connect")
    return parser


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(replay's own arguments, the ``--ros-args ... [--]`` sections).

    Not ``rclpy.utilities.remove_ros_args``: rcl also takes a bare ``old:=new`` outside
    ``--ros-args`` as a (deprecated) remap rule, which would swallow ``--remap old:=new``.
    """
    own: list[str] = []
    ros: list[str] = []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == "--":
            in_ros = False
        else:
            (ros if in_ros else own).append(arg)
    return own, ros


def main(argv: Sequence[str] | None = None) -> int:
    from quad_mpc.bag import BagError
    from quad_mpc.signals import signals_raising
    from quad_sim.errors import QuadError

    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(own)
        if args.tolerance < 0.0:
            parser.error(f"--tolerance must be >= 0, got {args.tolerance:g}")
    except UsageError as exc:
        err(exc)
        return EXIT_BAD_INPUT
    runtime = None
    try:
        with signals_raising():      # until the runtime's own handlers are up
            reader = read_bag(args.bag, args.readable_part)
        runtime = Runtime([PROG, *ros])
        if args.regression:
            return regression(reader, args, runtime)
        return play(reader, args, runtime)
    except Interrupted:
        return 128 + (runtime.signum if runtime is not None else signal.SIGINT)
    except KeyboardInterrupt as exc:
        return 128 + getattr(exc, "signum", signal.SIGINT)
    except (BagError, BadInput) as exc:
        err(exc)
        return EXIT_BAD_INPUT
    except QuadError as exc:
        err(exc)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - one line, not a traceback
        if os.environ.get("QUAD_MPC_DEBUG"):
            raise
        err(f"unexpected error: {type(exc).__name__}: {exc}")
        return EXIT_DIFFERENT
    finally:
        if runtime is not None:
            runtime.close()
