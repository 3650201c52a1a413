# Reach: bring the grip point within 3 cm of a target 10 cm above the cube's start (±3 cm per
# axis). A cheap learning task (20 Hz control, 2 s episodes, gentle 0.3 rad/s velocity scale,
# a reward with a wide basin), and the task for arms without a gripper.
preset: reach
description: Reach a randomized target above the cube with the grip point.
task: reach
robot: panda
reach_height: 0.10
controller:
  velocity_scale: 0.3     # action 1 → 0.3 rad/s: random exploration stays near the target
reward:
  dist_sharpness: 3.0     # r_dist = 1 − tanh(3 d): a gradient out to ~0.5 m
  reach_dist: 5.0
  success: 5.0
success:
  reach_tolerance: 0.03   # [m]
timing:
  physics_dt: 0.002
  substeps: 25            # 20 Hz control
  episode_steps: 40       # 2 s
start_noise:
  reach_target: 0.03      # ± [m] per axis
  joints: 0.02            # ± [rad]
