# The task as the paper's original code ran it: velocity-error torques without B(q) or friction
# (kv = diag(8, 7, 6, 4, 2, 0.5, 0.1) N·m·s/rad), closing weight 0.5, success = a 1 cm lift.
# Unlike the original code, success still needs a real grasp with the cube off the table.
preset: paper_code
description: As the original code ran (paper_code controller, 1 cm lift, closing weight 0.5).
task: grasp_lift
robot: panda
controller:
  law: paper_code
  kv: [8.0, 7.0, 6.0, 4.0, 2.0, 0.5, 0.1]
timing:
  physics_dt: 0.002
  substeps: 2
  episode_steps: 600
reward:
  lift_grip: 0.5
success:
  lift_height: 0.01
start_noise:
  cube_xy: 0.0
  cube_yaw: 0.0
  joints: 0.0
