"""The lockstep simulator-controller protocol, ROS-free (specified in docs/protocol.md).

- :mod:`~quad_mpc.lockstep.messages`: the announcement and the confirmation, their one JSON
  form, :data:`PROTOCOL_VERSION`;
- :mod:`~quad_mpc.lockstep.simulator`: the simulator side's state machine;
- :mod:`~quad_mpc.lockstep.controller`: the controller side's state machine.

The machines hold no clock and no transport; the pieces they string together (the run token
:class:`~quad_mpc.stamps.Pairing`, the stamp rules :class:`~quad_mpc.stamps.StampGuard`,
sequence gaps :class:`~quad_mpc.stamps.SenderGaps`) live in :mod:`quad_mpc.stamps`.
"""

from quad_mpc.lockstep.controller import ControllerSide, ControllerState, Decision
from quad_mpc.lockstep.messages import (PROTOCOL_VERSION, Announcement, Confirmation,
                                        ProtocolError, VersionMismatch, announced_token,
                                        period_ns)
from quad_mpc.lockstep.simulator import PRESENCE_PERIOD, SimState, SimulatorSide, Step, Verdict

__all__ = ["PROTOCOL_VERSION", "PRESENCE_PERIOD", "Announcement", "Confirmation",
           "ControllerSide", "ControllerState", "Decision", "ProtocolError", "SimState",
           "SimulatorSide", "Step", "Verdict", "VersionMismatch", "announced_token",
           "period_ns"]
