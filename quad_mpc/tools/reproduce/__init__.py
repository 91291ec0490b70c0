"""``reproduce``: the paper's experiments side by side with its Table 2 and Figures 2-5.

Usage::

    reproduce                    # Table 2 (3 trajectories x {no disturbance, disturbance}
                                 # x {paper configuration, our fast configuration}) through
                                 # the ROS graph + the Figure 2 (N) and Figure 3 (disturbance)
                                 # sweeps in process
    reproduce --full             # the sweeps through the ROS graph too
    reproduce --scenario my.yaml # your own scenario file(s), same pipeline; a fleet file
                                 # (quad_mpc.fleet) flies every vehicle in one graph
    reproduce --in-process       # everything ROS-free (same core objects, all cores)

Every ROS run starts sim_node, mpc_node, reference_node and recorder_node as separate
processes in lockstep and leaves a bag under ``bags/<run>/<scenario>/``; the report goes to
``bags/<run>/report.md`` + ``report.json`` + ``figures/``. Every run gets a verdict (ok,
degraded, lost: quad_mpc.analysis.verdict). Exit codes: 0 every run completed and was analysed,
1 one did not (or, with --strict, one was lost), 2 bad arguments or scenario.

Modules: :mod:`.cases` (what runs, the paper's numbers), :mod:`.runner` (one case -> one
record), :mod:`.figures` (Figures 2-5), :mod:`.report` (report.md/json, computed sentences),
:mod:`.cli` (progress, final table, exit code), :mod:`.sample` (re-records bags/sample).
"""

from quad_mpc.tools.reproduce.cases import (D_SWEEP, N_SWEEP, PAPER_FIG3, PAPER_TABLE2, PRESETS,
                                            TRAJECTORIES, Case, build_cases, variant)
from quad_mpc.tools.reproduce.runner import HEADLINE, SECONDARY, run_case, run_fleet_case
from quad_mpc.tools.reproduce.cli import main

_variant = variant  # the name the end-to-end tests and the fingerprint use

__all__ = ["Case", "D_SWEEP", "HEADLINE", "N_SWEEP", "PAPER_FIG3", "PAPER_TABLE2", "PRESETS",
           "SECONDARY", "TRAJECTORIES", "build_cases", "main", "run_case", "run_fleet_case",
           "variant"]
