# A time-parametrized position/yaw reference that the controller samples over its whole
# prediction horizon. Published once with transient-local durability and republished when it
# changes (revision increments).
#
# Samples are on a uniform grid of trajectory time: sample k is at t = t0 + k * dt [s], where
# trajectory time 0 is ROS time start_time. Between samples the reference is interpolated linearly;
# after the last sample it holds the last position with zero velocity.
# Positions and velocities are world NED [m, m/s] (z down), yaw is ZYX yaw [rad].

std_msgs/Header header

builtin_interfaces/Time start_time   # ROS time of trajectory time 0
uint32 revision                      # increments on every change
float64 effective_time               # trajectory time [s] from which this revision applies
string name                          # e.g. "circle", "helix", "waypoints"
string spec_yaml                     # the generator's parameters, YAML (for humans and analysis)

float64 t0   # trajectory time of the first sample [s]
float64 dt   # grid step [s], > 0

float64[] x    # [m] NED
float64[] y    # [m] NED
float64[] z    # [m] NED (negative = above ground)
float64[] yaw  # [rad]
float64[] vx   # [m/s]; vx, vy, vz are either empty or the same length as x
float64[] vy
float64[] vz
