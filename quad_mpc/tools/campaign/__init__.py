"""``campaign``: Monte Carlo robustness and tuning sweeps over scenarios (the command
line and its documentation: :mod:`.cli`)."""

from quad_mpc.tools.campaign.cli import main

__all__ = ["main"]
