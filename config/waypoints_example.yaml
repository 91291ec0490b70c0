# Example waypoint file for {"type": "waypoints", "file": "config/waypoints_example.yaml"}.
# Frame NED (z down: z = -2 is 2 m altitude), SI units, yaw in rad.
# t is relative to the trajectory's t0, >= 0 and strictly increasing.
# yaw is optional, but then give it for every waypoint or for none (none = yaw 0).
# interpolation: quintic (default; zero velocity and acceleration at both ends) or cubic
# (clamped cubic spline; zero end velocities). See docs/trajectories.md.
interpolation: quintic
waypoints:
  - {t: 0.0,  position: [0.0, 0.0, -1.0], yaw: 0.0}
  - {t: 6.0,  position: [2.0, 0.0, -2.0], yaw: 0.0}
  - {t: 12.0, position: [2.0, 2.0, -2.5], yaw: 1.5707963267948966}
  - {t: 18.0, position: [0.0, 2.0, -2.0], yaw: 3.141592653589793}
  - {t: 24.0, position: [0.0, 0.0, -1.0], yaw: 3.141592653589793}
