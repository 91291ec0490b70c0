# The project's default configuration: faster control, full control horizon.
mpc:
  Ts: 0.02
  N: 30
  M: 30
  time_limit: 0.015
estimator:
  disturbance_model: input
