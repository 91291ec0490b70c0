# The paper's robustness claim (its Figure 3): RMSE stays put for input disturbances 0.1..1 on
# each input. Here the disturbance magnitude is swept 0..1 and the true mass is off by up to
# +/-30 % (the controller keeps the nominal model), in the paper's configuration and in ours.
name: disturbance_claim
description: >-
  Paper circle (Table 2) under a constant input disturbance d on every input, d in
  {0, 0.25, 0.5, 0.75, 1.0}, with the true mass scaled by U(0.7, 1.3); paper vs fast
  controller configuration.
base: circle
seed: 7
samples: 10
grid:
  controller.preset: [paper, fast]
  plant.input_disturbances:
    - []
    - [{kind: constant, value: [0.25, 0.25, 0.25, 0.25]}]
    - [{kind: constant, value: [0.5, 0.5, 0.5, 0.5]}]
    - [{kind: constant, value: [0.75, 0.75, 0.75, 0.75]}]
    - [{kind: constant, value: [1.0, 1.0, 1.0, 1.0]}]
random:
  plant.mismatch.mass: {uniform: [0.7, 1.3]}
failure: [lost]
worst: 5
