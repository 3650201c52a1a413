# The learn preset (modbot's learnable grasp-and-lift, 25 Hz, 4 s episodes) on the Panda arm carrying
# Baxter's electric gripper (robot panda_baxter_gripper, a tool swap of the module set).
preset: learn_baxter_gripper
description: The learn preset's grasp-and-lift on the Panda arm with Baxter's electric gripper.
task: grasp_lift
robot: panda_baxter_gripper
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
