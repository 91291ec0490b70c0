# A fleet: three vehicles on one circle (radius 2 m, 4 m up), 120 degrees apart, each with its
# own controller and estimator, on one simulated clock. Fly it with
#   scripts/run.sh reproduce --scenario config/scenarios/fleet_circles.yaml
# Every section but fleet is shared; fleet: <vehicle name> -> that vehicle's overrides
# (quad_mpc.fleet; the name is the vehicle's namespace: /uav2/state, ...).
name: fleet_circles
description: Three vehicles phase-shifted by 120 deg on one circle, fast controller.
duration: 20.943951023931955   # one period (2 pi / 0.3 s)
seed: 1
controller: {preset: fast}
trajectory: {type: circle, radius: 2.0, omega: 0.3, altitude: 4.0}
fleet:
  uav1:
    # Start at rest on each vehicle's first reference point.
    plant: {initial_state: [0.0, 2.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}
  uav2:
    seed: 2
    trajectory: {phase: 2.0943951023931953}
    plant: {initial_state: [1.7320508075688774, -1.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}
  uav3:
    seed: 3
    trajectory: {phase: 4.1887902047863905}
    plant:
      initial_state: [-1.7320508075688767, -1.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
      input_disturbances: [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
