"""``campaign``: Monte Carlo robustness and tuning sweeps over scenarios, on every core here
or on a Dask cluster, with a results table and a report.

    campaign run config/campaigns/mismatch_robustness.yaml     # local Dask cluster, all cores
    campaign run FILE --scheduler tcp://127.0.0.1:8786         # an existing Dask cluster
    campaign run FILE --ros                                    # each run through the ROS graph
    campaign run FILE --only g1-s07 --rerun                    # one run again, alone
    campaign list FILE                                         # validate, list the runs

A campaign file is a base scenario plus grids and seeded random distributions over dotted
paths into the scenario (format: :mod:`.spec`). Every run's scenario is built and checked
before any run starts. Finished runs are cached by the hash of their resolved scenario and
the code revision (``<out>/cache/``), so a rerun (after Ctrl-C, or with more samples) runs
only what is missing. Output in ``<out>`` (default ``bags/campaign_<name>/``):
``results.parquet`` (one row per run: :mod:`.results`), ``report.md`` + ``figures/``
(:mod:`.report`) and ``scenarios/<run>.yaml`` for the worst runs.

Exit codes: 0 done (failed runs are results, not errors), 1 interrupted by SIGINT or SIGTERM
(finished runs kept), 2 bad campaign file or arguments, or no scheduler at ``--scheduler``.
"""

from quad_mpc.tools.campaign.cli import main

__all__ = ["main"]
