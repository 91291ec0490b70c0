"""``python -m quad_mpc.bag``: see :mod:`quad_mpc.bag.cli`."""

import sys

from quad_mpc.bag.cli import main

if __name__ == "__main__":
    sys.exit(main())
