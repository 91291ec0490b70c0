"""What produced a published command: the one table of controller modes.

The values are those of the ``MODE_*`` constants of ``quad_msgs/MpcStatus`` (a ROS test checks
that they agree), so the node publishes them and the offline analysis names them from a bag
without either needing the other.
"""

from __future__ import annotations

import enum

from quad_mpc.mpc import MpcStatus


class ControlMode(enum.IntEnum):
    """``quad_msgs/MpcStatus.mode``: the source of the published command."""

    MPC = 0              # the QP solution
    SHIFTED_PLAN = 1     # solver failed: previous plan, shifted
    FALLBACK_LQR = 2     # solver failed repeatedly: hover LQR
    NO_REFERENCE = 3     # no reference yet: hover at the current position
    STALE_REFERENCE = 4  # reference too old: hold position at the last good estimate
    STALE_STATE = 5      # measurement too old: level attitude, hover thrust
    INVALID_INPUT = 6    # measurement rejected (non-finite / malformed): safe command

    @property
    def text(self) -> str:
        """The ``mode_text`` of the status message, e.g. ``"shifted_plan"``."""
        return self.name.lower()


_FROM_STATUS = {MpcStatus.OK: ControlMode.MPC, MpcStatus.INACCURATE: ControlMode.MPC,
                MpcStatus.NO_REFERENCE: ControlMode.NO_REFERENCE,
                MpcStatus.SHIFTED_PLAN: ControlMode.SHIFTED_PLAN,
                MpcStatus.FALLBACK_LQR: ControlMode.FALLBACK_LQR,
                # the safe command, as for a rejected measurement
                MpcStatus.CONTROLLER_FAULT: ControlMode.INVALID_INPUT}


def mode_of(status: MpcStatus) -> ControlMode:
    """The published mode of a controller step that ended with ``status``."""
    return _FROM_STATUS.get(status, ControlMode.FALLBACK_LQR)
