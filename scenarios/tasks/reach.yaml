# Reach: bring the grip point within 2 cm of a target 10 cm above the cube's start (±5 cm per
# axis). A cheap learning task, and the task for arms without a gripper.
preset: reach
description: Reach a randomized target above the cube with the grip point.
task: reach
robot: panda
reach_height: 0.10
timing:
  physics_dt: 0.002
  substeps: 2
  episode_steps: 200
start_noise:
  reach_target: 0.05
  joints: 0.02
