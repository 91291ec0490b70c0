"""Fault-injection campaigns against running nodes and the ``analyze`` CLI.

Each campaign is a function returning its figures (a dict), one module per campaign; the tests
(``test/multiprocess/test_faults.py``) run a CI-size share (:data:`common.CI`) and assert the
contract, ``bench/reliability.py --full`` runs the full counts and prints them.

2. Malformed messages: a lockstep ``mpc_node`` (its own process) gets malformed
   ``/quad/measurement`` and ``/quad/reference`` messages interleaved with valid ones. It must
   stay alive, answer every measurement (malformed ones with the safe command,
   MODE_INVALID_INPUT), publish only finite commands inside the input bounds, and count every
   rejection in ``MpcStatus.rejected_inputs_total``.
3. Dropouts: a realtime ``mpc_node`` fed at 50 Hz. Measurements stop for 0.5 s ->
   MODE_STALE_STATE with hover thrust within state_timeout + one control period of the last
   measurement, normal mode again with fresh data; a reference whose samples end ->
   MODE_STALE_REFERENCE once end + reference_timeout has passed.
4. Recording integrity: sim_node + mpc_node + recorder_node stopped by SIGINT at random times
   (complete bag, every grid topic a gap-free prefix from t = 0, consistent counts), and the
   recorder killed by SIGKILL (bag readable, only the last unflushed chunk lost); SIGINT to an
   mpc_node busy answering measurements (exit 0 with the final safe command within 2.5 s).
5. Corrupted bags: truncated / bit-flipped / absurd-length copies of ``bags/sample`` through the
   ``analyze`` executable: exit 0 (partial, with a warning) or 2 (one-line error), never a
   traceback, never a hang (10 s cap each).

6. Time integrity and floods (``stamps``): well-formed messages with wrong stamps (duplicate,
   replayed, future, int32 maximum, wrapped overflow) and old reference revisions injected into
   a lockstep sim_node + mpc_node run: none may reach the estimator or the plant and the states
   must be bit-identical to the clean run; a 5,000-measurement flood: every one answered or
   counted lost (``MpcStatus.messages_lost_total``), the node alive.

(Campaign 1, property-based tests of the core, is test/core/test_properties.py.)

Timing: the tests assert what holds at any load (bench/faults/dropouts.py: each dropout detected
within :data:`~bench.faults.dropouts.WAIT`, never early, at most state_timeout / Ts + 2 normal
control ticks on the last measurement, a stale reference stays stale); the detection latency
against its specification (state_timeout + Ts after the last measurement; Ts after the
reference's end + reference_timeout) is a figure the bench prints, since a starved process
delays it without bound.
"""

