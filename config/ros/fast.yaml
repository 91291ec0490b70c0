# ROS params file of the fast controller preset, for every node (--params-file).
# Generated from config/fast.yaml by `python -m quad_mpc.config --write`; do not edit.
/**:
  ros__parameters:
    control_period: 0.02
    mpc.Ts: 0.02
    mpc.N: 30
    mpc.M: 30
    mpc.output_weights: [2.0, 2.0, 10.0, 1.0]
    mpc.input_weights: [0.0, 3.0, 3.0, 0.0]
    mpc.input_rate_weights: [1.0, 30.0, 30.0, 10.0]
    mpc.velocity_weights: [2.0, 2.0, 3.0]
    mpc.terminal_cost: true
    mpc.motor_constraints: false
    mpc.soft_limits.x: [-.inf, .inf]
    mpc.soft_limits.y: [-.inf, .inf]
    mpc.soft_limits.z: [-.inf, .inf]
    mpc.soft_limits.vx: [-.inf, .inf]
    mpc.soft_limits.vy: [-.inf, .inf]
    mpc.soft_limits.vz: [-.inf, .inf]
    mpc.soft_limits.phi: [-0.5, 0.5]
    mpc.soft_limits.theta: [-0.5, 0.5]
    mpc.soft_limits.psi: [-.inf, .inf]
    mpc.soft_limits.p: [-.inf, .inf]
    mpc.soft_limits.q: [-.inf, .inf]
    mpc.soft_limits.r: [-.inf, .inf]
    mpc.max_reference_distance: 5.0
    mpc.max_yaw_error: 1.0
    mpc.yaw_frame_threshold: 0.1
    mpc.soft_penalty: 100.0
    mpc.eps_abs: 0.0001
    mpc.eps_rel: 0.0001
    mpc.max_iter: 4000
    mpc.time_limit: 0.01
    mpc.polishing: false
    mpc.check_termination: 5
    mpc.adaptive_rho: true
    mpc.rho: 0.1
    mpc.scaling: 1
    mpc.fallback_steps: 5
    mpc.model: hover
    mpc.solver: daqp
    estimator.disturbance_model: input_lateral
    estimator.process_noise: [1.0e-06, 1.0e-06, 1.0e-06, 0.0001, 0.0001, 0.0001, 1.0e-06,
      1.0e-06, 1.0e-06, 0.001, 0.001, 0.001]
    estimator.disturbance_noise: [0.01]
    estimator.measurement_noise: [0.0001, 0.0001, 0.0001, 1.0e-05, 1.0e-05, 1.0e-05]
    estimator.yaw_frame_threshold: 0.1
