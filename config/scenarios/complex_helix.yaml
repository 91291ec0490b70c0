# Paper section 4: complex helix x = cos(0.05t) - cos^3(0.05t), y = sin(0.05t) - sin^3(0.05t),
# z = -0.3 t.
name: complex_helix
description: Paper Table 2, complex helix, one period (2 pi / 0.05 s), paper configuration.
duration: 125.66370614359172
seed: 0
controller: {preset: paper}
plant:
  initial_state: [0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: []
trajectory: {type: complex_helix}
