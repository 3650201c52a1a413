# modbot's recommended grasp-and-lift preset: the paper's equations (computed-torque controller
# with B, C, g from Pinocchio; closing weight 0.1; success = 10 cm lift while grasped) plus small
# start-state noise, so that success *rates* mean something.
preset: default
description: The paper's task and controller as written, with small start-state noise.
task: grasp_lift
robot: panda
controller:
  law: computed_torque
  velocity_scale: 1.0  # action 1 → 1 rad/s
timing:
  physics_dt: 0.002
  substeps: 2
  episode_steps: 600
reward:
  lift_grip: 0.1
success:
  lift_height: 0.10
  require_grasp: true
  require_off_table: true
start_noise:
  cube_xy: 0.02    # ± [m]
  cube_yaw: 0.2    # ± [rad]
  joints: 0.02     # ± [rad]
