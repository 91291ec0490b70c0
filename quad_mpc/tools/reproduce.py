"""`reproduce` (skeleton: filled in by a later issue)."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce", description="reproduce (not implemented yet)")
    parser.parse_args(argv)
    print("reproduce: not implemented yet", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
