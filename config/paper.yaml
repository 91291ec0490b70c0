# The paper's controller configuration (section 4): Ts = 0.25 s, N = 30, M = 2, linear model at
# hover, the paper's input bounds (from the vehicle: 0 < u1 < 90 N, |u2|, |u3| < 22.52 N,
# |u4| < 1.08 N m). The paper gives no weights: these are the MATLAB MPC toolbox defaults the
# paper's Simulink model would have used (output weight 1, MV-rate weight 0.1, MV weight 0).
# Why and what they achieve: docs/controller.md.
mpc:
  Ts: 0.25                                  # sampling period [s]
  N: 30                                     # prediction horizon [steps] (7.5 s)
  M: 2                                      # control horizon [steps]; later moves held
  output_weights: [1.0, 1.0, 1.0, 1.0]      # Wy on x, y, z [1/m] and yaw [1/rad]
  input_weights: [0.0, 0.0, 0.0, 0.0]       # Wu on u - u_steady
  input_rate_weights: [0.1, 0.1, 0.1, 0.1]  # Wdu on each move
  velocity_weights: [0.0, 0.0, 0.0]         # no velocity term (not in the paper)
  terminal_cost: false                      # MATLAB has none
  motor_constraints: false                  # the paper bounds u only (eqs. 28-30)
  soft_limits:                              # the paper's angle limits (section 3.4), soft
    phi: [-3.141592653589793, 3.141592653589793]
    theta: [-1.5707963267948966, 1.5707963267948966]
  max_reference_distance: 0.0               # reference governor off (not in the paper)
  max_yaw_error: 0.0                        # yaw governor off (not in the paper)
  yaw_frame_threshold: 0.0                  # one linearization yaw, as in the paper
  soft_penalty: 100.0                       # L1 penalty per rad of violation per step
  eps_abs: 1.0e-4
  eps_rel: 1.0e-4
  max_iter: 4000
  time_limit: 0.1                           # [s], < Ts
  polishing: false
  check_termination: 5
  adaptive_rho: true
  rho: 0.1
  scaling: 1
  fallback_steps: 5                         # shifted plan for up to 5 steps, then LQR
  solver: osqp                              # keeps the reproduced Table 2 numbers (README)
estimator:
  disturbance_model: input                  # constant input disturbance: offset-free
  process_noise: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4, 1.0e-4, 1.0e-4,
                  1.0e-6, 1.0e-6, 1.0e-6, 1.0e-3, 1.0e-3, 1.0e-3]
  disturbance_noise: 1.0e-2
  measurement_noise: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-5, 1.0e-5, 1.0e-5]
  yaw_frame_threshold: 0.0                  # one linearization yaw, as in the paper
