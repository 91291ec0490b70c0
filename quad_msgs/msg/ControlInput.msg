# Control input of the '+' quadcopter as in the paper's eqs. 1-4 (before motor saturation).
#
#   u1 = kf (W1 + W2 + W3 + W4)       total thrust, along -z body (up)    [N]
#   u2 = kf (W4 - W2)                 roll thrust difference             [N]
#   u3 = kf (W1 - W3)                 pitch thrust difference            [N]
#   u4 = kM (W1 - W2 + W3 - W4)       yaw moment about +z body (FRD)     [N m]
# with W_i = Omega_i^2 the squared rotor speeds.
#
# header.stamp is the stamp of the measurement/state this command answers (lockstep matching).
# The command is held (zero-order hold) until valid_until.

std_msgs/Header header

# run_token: the run this command belongs to (the token the controller confirmed on
# /quad/controller_ready; 0 = not paired with any run). sequence: 1, 2, 3, ... over the commands
# the controller published with this token, so the simulator counts lost commands from the gaps.
uint64 run_token
uint64 sequence

float64 u1   # [N]
float64 u2   # [N]
float64 u3   # [N]
float64 u4   # [N m]

builtin_interfaces/Time valid_until
