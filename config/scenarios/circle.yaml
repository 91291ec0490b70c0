# Paper section 4: circular trajectory x = sin(0.1 t), y = cos(0.1 t), z = -4 m (NED).
name: circle
description: Paper Table 2, circle, one period (2 pi / 0.1 s), paper controller configuration.
duration: 62.83185307179586   # one period [s]
seed: 0
controller: {preset: paper}
plant:
  # Start at rest on the trajectory's first point (the paper gives no initial state).
  initial_state: [0.0, 1.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: []
trajectory: {type: circle}
