# Tuning by numbers instead of trial and error: the prediction horizon N and the position
# weights of the fast configuration, over the paper's circle with the paper's input
# disturbance and the true mass and inertia off by up to +/-20 %.
name: tuning_sweep
description: >-
  Fast configuration on the paper circle with the input disturbance [0.1]*4: N in {10, 20, 30,
  40} (M = 10) x output weights (x, y, z, yaw) in {(1, 1, 5, 1), (2, 2, 10, 1), (4, 4, 20, 1)},
  true mass and inertia scaled by U(0.8, 1.2) each.
base: circle
seed: 11
samples: 5
overrides:
  controller.preset: fast
  plant.input_disturbances: [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
  controller.mpc.M: 10
grid:
  controller.mpc.N: [10, 20, 30, 40]
  controller.mpc.output_weights:
    - [1.0, 1.0, 5.0, 1.0]
    - [2.0, 2.0, 10.0, 1.0]
    - [4.0, 4.0, 20.0, 1.0]
random:
  plant.mismatch.mass: {uniform: [0.8, 1.2]}
  plant.mismatch.inertia: {uniform: [0.8, 1.2]}
failure: [lost]
worst: 5
