"""``replay``: play a bag back onto its topics, or re-run the controller against it.

Usage::

    replay BAG [--rate R | --fast] [--clock [HZ]] [--topics T ...] [--remap OLD:=NEW ...]
               [--start S] [--loop] [--delay S] [--wait-for-subscribers S]
               [--ack-timeout S] [--readable-part] [--ros-args ...]
    replay BAG --regression [--tolerance TOL] [--step-timeout S] [--ros-args ...]

Playback publishes every recorded message's CDR bytes unchanged, in the order they are stored
(file order: for our recorder, reception order), each at its recorded log time relative to the
start, scaled by ``1/rate`` (``--fast``: no waiting). quad_mpc bags are logged in simulated time
(see recorder_node), so ``--rate 1`` plays a run at its real, simulated pace. Works for
quad_mpc bags and for bags recorded by rosbag2 with MCAP storage, for any message type installed
here (the class is imported from the recorded type name, ``quad_msgs/msg/QuadState`` ->
``quad_msgs.msg``). Each
publisher's QoS follows the recorded ``offered_qos_profiles``: reliable unless a publisher was
best effort, transient local if every publisher was (latched topics such as /quad/reference),
depth as recorded (default 10). Nothing is published before the subscribers are discovered
unless you wait for them (``--wait-for-subscribers``, ``--delay``); at the end replay waits up to
``--ack-timeout`` seconds for the last messages to be acknowledged.

Regression mode starts a fresh ``mpc_node`` process (resolved like ``ros2 run``) with the
parameters recorded under ``mpc_node`` in the bag's ``run_config`` metadata, feeds it the
recorded ``/quad/reference`` and then, in lockstep, every recorded ``/quad/measurement``
(``/quad/state`` at the control instants for ``estimator_mode: passthrough``), waiting for each
answer on ``/quad/control``, and compares the answers with the recorded controls of the same
stamp. Measurements the recorded controller never answered (no control or status of their
stamp was recorded) are not fed. Both run in the current ROS environment: nothing else may
publish on the controller's input topics meanwhile (use another ROS_DOMAIN_ID to be sure).

A bag its recorder never closed (killed: no metadata.yaml) is first reindexed in place, as
``python -m quad_mpc.bag reindex`` does, and a note on stderr says so. A damaged or truncated
bag is refused (exit 2) with a line saying how much of it is readable; ``--readable-part``
plays (or compares) that part.

Exit codes: 0 success (regression: every compared step within ``--tolerance``), 1 regression
differences (or the fresh controller stopped answering), 2 unusable input (bad options, bag
unreadable or lacking what the mode needs, controller failed to start), 130 interrupted
(SIGINT; 143 for SIGTERM). Errors are one line on stderr, never a traceback.
"""

from quad_mpc.ros.replay.cli import build_parser, main, split_ros_args
from quad_mpc.ros.replay.play import playback_qos

__all__ = ["build_parser", "main", "playback_qos", "split_ros_args"]
