"""``reproduce``: the paper's experiments side by side with its Table 2 and Figures 2-5 (the
command line and its documentation: :mod:`.cli`)."""

from quad_mpc.tools.reproduce.cases import (D_SWEEP, N_SWEEP, PAPER_FIG3, PAPER_TABLE2, PRESETS,
                                            TRAJECTORIES, Case, build_cases, variant)
from quad_mpc.tools.reproduce.runner import HEADLINE, SECONDARY, run_case, run_fleet_case
from quad_mpc.tools.reproduce.cli import main

_variant = variant  # the name the end-to-end tests and the fingerprint use

__all__ = ["Case", "D_SWEEP", "HEADLINE", "N_SWEEP", "PAPER_FIG3", "PAPER_TABLE2", "PRESETS",
           "SECONDARY", "TRAJECTORIES", "build_cases", "main", "run_case", "run_fleet_case",
           "variant"]
