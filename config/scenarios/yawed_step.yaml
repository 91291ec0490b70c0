# Beyond the paper: the Figure 3 step while turning to face west (yaw pi/2 in NED, from 0),
# with the paper's input disturbance. The paper's single linearization at yaw 0 cannot fly this
# (the vehicle diverges); the default configuration's heading frame and yaw governor
# (docs/controller.md, section 1) can. The turn needs large yaw torques: with the box bounds on
# u alone the MPC may command rotor speeds the motors cannot give, and the saturated motors then
# lose thrust (measured in process: z sags 1.65 m below the start, tilt 0.65 rad). The exact
# per-motor constraints remove that: z RMSE 0.62 m, the same as the step without the turn (0.60).
name: yawed_step
description: Step to (3, 2, -5) while turning from yaw 0 to pi/2, project configuration.
duration: 20.0
seed: 0
controller: {preset: fast, mpc: {motor_constraints: true}}
plant:
  initial_state: [0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  input_disturbances: [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
trajectory: {type: setpoint, position: [3.0, 2.0, -5.0], yaw: 1.5707963267948966}
