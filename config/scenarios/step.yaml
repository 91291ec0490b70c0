# Paper Figure 3: step from hover at the origin to x = 3, y = 2, z = -5 m.
name: step
description: Paper Figure 2/3 step reference to (3, 2, -5), paper controller configuration.
duration: 20.0
seed: 0
controller: {preset: paper}
plant:
  initial_state: [0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: []
trajectory: {type: setpoint, position: [3.0, 2.0, -5.0]}
