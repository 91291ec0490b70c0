"""Command line: ``python -m quad_mpc.bag {info,recover,reindex}``."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from quad_mpc.bag.errors import BagError
from quad_mpc.bag.reader import BagReader
from quad_mpc.bag.recovery import recover, reindex
from quad_mpc.bag.writer import COMPRESSIONS
from quad_sim.errors import ConfigError

__all__ = ["main"]


def main(argv: Sequence[str] | None = None, prog: str = "python -m quad_mpc.bag",
         name: str = "quad_mpc.bag") -> int:
    """``python -m quad_mpc.bag info BAG`` | ``recover SRC DST`` | ``reindex BAG``; returns the
    exit code. ``recorder_node --reindex BAG`` is this command's ``reindex BAG`` (``prog``:
    the command in its usage, ``name``: the one that starts its error lines).

    Exit codes: 0 done (``info`` of a damaged bag too: it says so), 2 unusable input.
    """
    import argparse
    import json

    parser = argparse.ArgumentParser(prog=prog,
                                     description="Inspect or recover a rosbag2 MCAP bag.")
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="topics, counts, metadata records, damage (JSON)")
    info.add_argument("bag")
    rec = sub.add_parser("recover", help="rewrite the readable part of a damaged bag")
    rec.add_argument("src")
    rec.add_argument("dst", help="new bag directory")
    rec.add_argument("--compression", choices=COMPRESSIONS, default="zstd")
    rei = sub.add_parser("reindex", help="complete a bag whose recorder was killed, in place "
                         "(summary, footer, metadata.yaml), like `ros2 bag reindex`")
    rei.add_argument("bag", help="bag directory")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            result = BagReader(args.bag).summary()
        elif args.command == "reindex":
            result = reindex(args.bag)
        else:
            result = recover(args.src, args.dst, compression=args.compression)
    except (BagError, ConfigError) as exc:
        print(f"{name}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    try:
        print(json.dumps(result, indent=2))
        sys.stdout.flush()
    except BrokenPipeError:   # e.g. `... info BAG | head`: the reader left, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())