"""``controller-bench``: every selected controller over one standard suite, one table.

:mod:`~quad_mpc.tools.controller_bench.suite` defines the cells (trajectory x condition),
:mod:`~quad_mpc.tools.controller_bench.cli` flies them on the campaign's Dask cluster
(:mod:`quad_mpc.tools.campaign.execute`) and writes the table and figures.
"""
