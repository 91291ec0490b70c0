import sys

from quad_mpc.tools.reproduce.cli import main

sys.exit(main())
