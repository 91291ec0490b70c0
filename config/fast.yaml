# The project's default configuration (= MpcConfig() / EstimatorConfig() defaults): 50 Hz,
# full control horizon, DARE terminal cost (needed: the 0.6 s horizon alone is unstable),
# velocity tracking, reference feed-forward, soft tilt limits, reference governor. Tracks the
# paper's trajectories better than config/paper.yaml on every axis. Why and what it achieves:
# docs/controller.md.
mpc:
  Ts: 0.02                                  # sampling period [s]
  N: 30                                     # prediction horizon [steps] (0.6 s)
  M: 30                                     # control horizon [steps]
  output_weights: [2.0, 2.0, 10.0, 1.0]     # Wy on x, y, z [1/m] and yaw [1/rad]
  input_weights: [0.0, 3.0, 3.0, 0.0]       # Wu on u - u_ref: damps the tilt torques
  input_rate_weights: [1.0, 30.0, 30.0, 10.0]  # Wdu on each move: tilt ~0.3 rad on a 6 m step
  velocity_weights: [2.0, 2.0, 3.0]         # Wv on v - v_ref [s/m]: no overshoot on steps
  terminal_cost: true                       # infinite-horizon (DARE) cost-to-go at x_N
  motor_constraints: false
  soft_limits:                              # keep the linear model valid
    phi: [-0.5, 0.5]
    theta: [-0.5, 0.5]
  max_reference_distance: 5.0               # [m] reference governor: far steps are flown
                                            # by chasing a point <= 5 m ahead
  max_yaw_error: 1.0                        # [rad] yaw governor: big turns at a bounded pace
  yaw_frame_threshold: 0.1                  # [rad] heading frame: model valid at any yaw
  soft_penalty: 100.0                       # L1 penalty per rad of violation per step
  eps_abs: 1.0e-4
  eps_rel: 1.0e-4
  max_iter: 4000
  time_limit: 0.01                          # [s], < Ts
  polishing: false
  check_termination: 5
  adaptive_rho: true
  rho: 0.1
  scaling: 1
  fallback_steps: 5
  solver: daqp                              # exact QP solution, 3.5x faster step (README)
estimator:
  disturbance_model: input_lateral         # input bias + horizontal force (offset-free)
  process_noise: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4, 1.0e-4, 1.0e-4,
                  1.0e-6, 1.0e-6, 1.0e-6, 1.0e-3, 1.0e-3, 1.0e-3]
  disturbance_noise: 1.0e-2                 # input states; the lateral pair 3e-5
  measurement_noise: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-5, 1.0e-5, 1.0e-5]
  yaw_frame_threshold: 0.1                  # [rad] as for the MPC
