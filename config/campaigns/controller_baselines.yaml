# The paper's MPC against the classical baselines on one vehicle population: the paper circle
# (one period, Table 2) in the fast configuration's control period, with and without the
# paper's input disturbance (0.1 on each input), the true mass and inertia off by up to
# +/-30 % (every controller keeps the nominal model). The same vehicles meet every cell.
name: controller_baselines
description: >-
  Paper circle, controllers mpc / pid / lqr (fast preset's Ts and estimator), with and without
  the input disturbance [0.1, 0.1, 0.1, 0.1], true mass and inertia scaled by U(0.7, 1.3).
base: circle
seed: 2027
samples: 10
overrides:
  controller.preset: fast
grid:
  controller.name: [mpc, pid, lqr]
  plant.input_disturbances:
    - []
    - [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
random:
  plant.mismatch.mass: {uniform: [0.7, 1.3]}
  plant.mismatch.inertia: {uniform: [0.7, 1.3]}
failure: [lost]
worst: 5
