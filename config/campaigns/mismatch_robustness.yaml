# Does the controller survive a vehicle it was not designed for? The paper tunes on the exact
# model and shows single runs; this campaign flies its circle (one period, Table 2) with the
# true mass and inertia off by up to +/-30 % (the controller keeps the nominal model), with
# and without the paper's input disturbance (0.1 on each input), in the paper's controller
# configuration and in ours (config/fast.yaml). The same 30 vehicles meet all four cells.
name: mismatch_robustness
description: >-
  Paper circle (Table 2) with the true mass and inertia scaled by U(0.7, 1.3) each, with and
  without the paper's input disturbance [0.1, 0.1, 0.1, 0.1], paper vs fast controller
  configuration; the controller keeps the nominal model.
base: circle
seed: 2024
samples: 30
grid:
  controller.preset: [paper, fast]
  plant.input_disturbances:
    - []
    - [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
random:
  plant.mismatch.mass: {uniform: [0.7, 1.3]}
  plant.mismatch.inertia: {uniform: [0.7, 1.3]}
failure: [lost]
worst: 5
