# Reach with the UR5 (no gripper): the reach preset on another arm, action 6-D.
preset: reach_ur5
description: Reach task on the UR5 of example-robot-data.
task: reach
robot: ur5
reach_height: 0.10
controller: {velocity_scale: 0.3}
reward: {dist_sharpness: 3.0, reach_dist: 5.0, success: 5.0}
success: {reach_tolerance: 0.03}
timing: {physics_dt: 0.002, substeps: 25, episode_steps: 40}
start_noise: {reach_target: 0.03, joints: 0.02}
