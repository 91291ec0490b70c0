# Paper section 4: helix x = sin(0.1 t), y = cos(0.1 t), z = -0.3 t (NED: climbing 0.3 m/s).
name: helix
description: Paper Table 2, helix, one period (2 pi / 0.1 s), paper controller configuration.
duration: 62.83185307179586
seed: 0
controller: {preset: paper}
plant:
  initial_state: [0.0, 1.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: []
trajectory: {type: helix}
