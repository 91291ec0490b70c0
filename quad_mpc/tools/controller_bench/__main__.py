import sys

from quad_mpc.tools.controller_bench.cli import main

sys.exit(main())
