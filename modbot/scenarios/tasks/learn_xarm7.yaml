# The learn preset (modbot's learnable grasp-and-lift, 25 Hz, 4 s episodes) on the xArm7 of
# example-robot-data carrying the Franka hand (robot xarm7_hand, assembled from modules).
preset: learn_xarm7
description: The learn preset's grasp-and-lift on the xArm7 with the Franka hand.
task: grasp_lift
robot: xarm7_hand
controller:
  law: computed_torque
  velocity_scale: 1.0  # action 1 → 1 rad/s
timing:
  physics_dt: 0.002
  substeps: 20       # 25 Hz control
  episode_steps: 100 # 4 s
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
