# The paper as written: eq. 1-6 with the paper's weights, success = cube 0.10 m above its start
# while grasped, no start-state noise (every episode starts the same).
preset: paper
description: The paper as written (eq. 1-6, 10 cm lift), deterministic start.
task: grasp_lift
robot: panda
controller:
  law: computed_torque
timing:
  physics_dt: 0.002
  substeps: 2
  episode_steps: 600
reward:
  lift_grip: 0.1
success:
  lift_height: 0.10
start_noise:
  cube_xy: 0.0
  cube_yaw: 0.0
  joints: 0.0
