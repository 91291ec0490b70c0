# The flight envelope experiment's base scenario (reproduce --envelope): a radius-2 m circle at
# 4 m altitude, started at rest on its first point, flown for three periods; the error is
# evaluated over the last one. reproduce --envelope sets omega (1, 1.5, 2, 2.5, 3 rad/s), the
# duration (3 x 2 pi / omega), the plant (nominal, or mass x 1.25 and inertia x 1.3) and the
# controller (hover: the project's default configuration, config/fast.yaml; ltv and nmpc:
# config/envelope.yaml). Results: docs/controller.md, section 8.
name: envelope
description: Radius-2 m circle at omega rad/s, three periods from rest, envelope configuration.
duration: 18.84955592153876   # three periods at 1 rad/s [s]
seed: 0
controller: {preset: envelope}
plant:
  initial_state: [0.0, 2.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: []
trajectory: {type: circle, radius: 2.0, omega: 1.0, altitude: 4.0}
