# The envelope configuration: the fast preset (config/fast.yaml) tuned for the nonlinear models
# (mpc.model ltv | nmpc) on fast circles (reproduce --envelope: radius 2 m, omega up to 3 rad/s,
# tilt up to 63 deg). Beyond fast.yaml: per-motor constraints (the yaw torque a steep circle at
# a fixed heading asks for exceeds what the rotors give: without the rows the QP plans it and the
# motors saturate), soft tilt limits at 1.2 rad instead of 0.5 (the 3 rad/s circle needs 1.07),
# and x, y, yaw weighted more (a tilted vehicle's yaw steers its thrust; the heavier yaw weight
# keeps the plan from using it). What it achieves, measured: docs/controller.md, section 8.
mpc:
  model: ltv                                # linear time-varying MPC (hover | ltv | nmpc)
  solver: daqp                              # ltv: the QP condensed each step, on DAQP
  Ts: 0.02                                  # sampling period [s]
  N: 30                                     # prediction horizon [steps] (0.6 s)
  M: 30                                     # control horizon [steps] (ltv, nmpc need M = N)
  output_weights: [4.0, 4.0, 10.0, 5.0]     # Wy on x, y, z [1/m] and yaw [1/rad]
  input_weights: [0.0, 3.0, 3.0, 0.0]       # Wu on u - u_ref (u_ref: flatness feed-forward)
  input_rate_weights: [1.0, 30.0, 30.0, 10.0]  # Wdu on each move
  velocity_weights: [2.0, 2.0, 3.0]         # Wv on v - v_ref [s/m]
  terminal_cost: true                       # hover DARE cost-to-go at x_N, turned to the yaw
  motor_constraints: true                   # 0 <= Omega_i^2 <= omega_max^2 on every move
  soft_limits:
    phi: [-1.2, 1.2]
    theta: [-1.2, 1.2]
  max_reference_distance: 5.0               # [m] reference governor
  max_yaw_error: 1.0                        # [rad] yaw governor
  yaw_frame_threshold: 0.1                  # [rad] (hover model only)
  soft_penalty: 100.0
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
estimator:
  disturbance_model: input_lateral         # input bias + horizontal force (offset-free)
  process_noise: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4, 1.0e-4, 1.0e-4,
                  1.0e-6, 1.0e-6, 1.0e-6, 1.0e-3, 1.0e-3, 1.0e-3]
  disturbance_noise: 1.0e-2                 # input states; the lateral pair 3e-5
  measurement_noise: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-5, 1.0e-5, 1.0e-5]
  yaw_frame_threshold: 0.1
