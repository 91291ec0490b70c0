# What the simulated sensor reports: a subset of the 12-element state, with noise.
#
# State index order (the paper's): 0 x, 1 y, 2 z, 3 vx, 4 vy, 5 vz, 6 phi, 7 theta, 8 psi,
# 9 p, 10 q, 11 r. Positions/velocities in world NED [m, m/s], Euler angles ZYX [rad],
# body rates about body FRD axes [rad/s]. The default sensor measures 0 1 2 6 7 8
# (position and Euler angles).
#
# header.stamp is the simulated time at which the measurement was taken. In lockstep mode the
# simulator waits for a quad_msgs/ControlInput whose header.stamp equals this stamp.

std_msgs/Header header

# run_token pairs the message with one run (quad_mpc.stamps, docs/reliability.md): the random
# token sim_node draws for its run and announces on /quad/run_config. 0 = no token (a source
# outside the start handshake). A node paired with a run rejects messages with another token.
# sequence: 1, 2, 3, ... over the measurements the sender published with this token, so the
# controller counts lost samples (its own sender's and foreign ones) from the gaps. A lockstep
# simulator that re-sends an unanswered measurement sends it with the same sequence number.
uint64 run_token
uint64 sequence

uint8[] indices    # which state components are measured (each 0..11, no repeats)
float64[] values   # measured values, same length and order as indices
