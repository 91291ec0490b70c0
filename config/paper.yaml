# The paper's controller configuration (section 4): Ts = 0.25 s, N = 30, M = 2, hover model.
mpc:
  Ts: 0.25
  N: 30
  M: 2
  time_limit: 0.2
estimator:
  disturbance_model: input
