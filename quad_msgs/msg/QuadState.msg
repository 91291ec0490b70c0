# Full rigid-body state of the simulated quadcopter, in the paper's frames.
#
# Frames and conventions (see docs/architecture.md):
#  - world frame: NED (x north, y east, z down), frame_id "world_ned". An altitude of 4 m is z = -4.
#  - body frame: FRD (x forward, y right, z down).
#  - attitude: ZYX Euler angles, R_world_body = Rz(yaw) Ry(pitch) Rx(roll).
#  - rotors ('+' configuration): 1 front, 2 right, 3 back, 4 left.
# For ENU/FLU tools (RViz, Foxglove) the same state is mirrored on /quad/odom as nav_msgs/Odometry.
#
# header.stamp is the simulated time of the state (the /clock time).

std_msgs/Header header

# run_token pairs the message with one run (quad_mpc.stamps, docs/reliability.md): the random
# token sim_node draws for its run and announces on /quad/run_config. 0 = no token (a source
# outside the start handshake). A node paired with a run rejects messages with another token.
uint64 run_token

geometry_msgs/Vector3 position    # world NED position [m]
geometry_msgs/Vector3 velocity    # world NED velocity [m/s]
geometry_msgs/Vector3 euler       # x = roll phi, y = pitch theta, z = yaw psi [rad], ZYX order
geometry_msgs/Vector3 body_rates  # x = p, y = q, z = r about body FRD axes [rad/s]
float64[4] rotor_speeds           # Omega_1..Omega_4 [rad/s], after motor saturation
