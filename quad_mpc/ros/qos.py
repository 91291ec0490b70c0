"""QoS profiles of the quad_mpc graph (one place for all nodes; topic names: quad_mpc.topics).

Lockstep runs must be lossless and deterministic, so data topics are RELIABLE with deep
history; the reference is TRANSIENT_LOCAL so late joiners (controller, recorder, viewers) still
get it. /clock is published RELIABLE: rclpy's best-effort clock subscribers accept it, and the
recorder can record it losslessly.
"""

import copy

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Measurement, control, status, odometry, clock, setpoint: reliable, 2000 deep.

The depth is the writer's repair window. A reader that is starved of CPU misses messages on
first delivery, and the reliable protocol resends them only if the writer still holds them one
heartbeat later. With 200, a recorder under CPU load lost up to 1,502 states of a 63 s run;
with 2,000, none were lost in the load test (test/e2e/test_recording_stall.py) while the state
went through DATA too. The state now has :data:`GRID`."""

GRID = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""The state on the output grid (sim_node's /quad/state): reliable, 10,000 deep.

The busiest topic: 25 states per control step in the paper's 4 Hz configuration, at the 72x
real time a warm lockstep run reaches, 7,200/s (2,200/s at the 22x of before). A recorder frozen
for 0.5 s (test/e2e/test_recording_stall.py) then needs ~3,600 resent; with DATA's 2,000 it lost
719 of 6,301 states, with 10,000 (1.4 s of that stream) none in 3 of 3. It costs memory only as
the history fills (a few MB), no time per publish."""

PAIRED_INPUT = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
"""What sim_node subscribes to the controls with: reliable, keep all.

A keep-last reader queue is shared by every writer on the topic: a flood from another writer
pushed the controller's command out of it and stalled a lockstep run (4 of 6 floods of 5,000;
docs/reliability.md); keep-all, 0 of 13. The queue still has a size (Fast DDS resource limits):
a sample that arrives while it is full is dropped without an event, so a flood larger than the
queue can still drop the controller's command (floods of 50,000: a lockstep timeout in 3 of 26
runs before the simulator re-sent unanswered measurements, sim_node ``resend_period``; the
controller then answers again). The flooder's drops show as gaps in its sequence numbers.
Foreign samples are rejected by run token in the callback (:class:`quad_mpc.stamps.Pairing`).
Durability and reliability match ``DATA`` publishers. mpc_node keeps ``DATA`` for its
measurements: there the newest samples must arrive, so that the Ts grid of their stamps shows
every loss; a simulator's measurement that a flood pushes out is re-sent."""


LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Reference trajectory and its viewer path: the last message is kept for late joiners."""

RECORD = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""What the recorder subscribes with (as deep as DATA, so a burst of repairs after a stall, or
of a fast lockstep run, is not dropped before the recorder takes it)."""

VIEW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                  reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
"""What the live viewer subscribes with: best effort, so a slow viewer is never a reader that
the reliable writers repair for or wait on (``wait_for_all_acked``); it may miss messages."""



def with_deadline(profile: QoSProfile, seconds: float) -> QoSProfile:
    """``profile`` with a QoS deadline of ``seconds`` (0 = none, the DDS default: infinite).

    Deadlines take both sides: a subscription that requests one only matches publishers that
    offer one at least as short (rclpy logs the incompatible policy otherwise), which is why
    the project's deadlines are opt-in parameters and off by default.
    """
    out = copy.copy(profile)
    if seconds > 0.0:
        out.deadline = Duration(nanoseconds=int(round(seconds * 1e9)))
    return out
