"""``python -m quad_mpc.config``: print or regenerate the files generated from the schema.

    python -m quad_mpc.config --write        # config/ros/{paper,fast}.yaml, docs/configuration.md
    python -m quad_mpc.config --ros PRESET   # print a preset's ROS params file
"""

from __future__ import annotations

import argparse
import sys

from quad_mpc.config.generate import PRESETS, ros_params_text, write
from quad_sim.errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quad_mpc.config", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", action="store_true", help="regenerate the generated files")
    group.add_argument("--ros", metavar="PRESET", help=f"print a preset's ROS params file "
                       f"(shipped: {', '.join(PRESETS)})")
    args = parser.parse_args(argv)
    try:
        if args.ros:
            sys.stdout.write(ros_params_text(args.ros))
            return 0
        for path in write():
            print(f"wrote {path}")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
