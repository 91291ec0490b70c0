"""The ROS 2 nodes: thin wrappers that hold the core objects (see docs/architecture.md)."""

import os

# One numerical thread per node process, set before numpy is imported (it is, by every node
# module, after this package): the controller's linear algebra is 12-state sized, so a BLAS
# thread pool only competes with the other nodes for the cores. It also matters for shutdown:
# pool threads started at import do not have SIGINT/SIGTERM blocked (main_for blocks them
# later), so a Ctrl-C could land in one of them while OSQP's handler is installed and be lost.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
