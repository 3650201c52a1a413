# Reach with the UR5 (no gripper): the same env, action 6-D.
preset: reach_ur5
description: Reach task on the UR5 of example-robot-data.
task: reach
robot: ur5
reach_height: 0.10
timing:
  episode_steps: 200
start_noise:
  reach_target: 0.05
  joints: 0.02
