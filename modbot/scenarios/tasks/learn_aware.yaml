# modbot's learnable grasp-and-lift preset (tasks/learn.yaml) with the fault-aware observation of
# issue 25: every observation also carries the momentum observer's residual of each arm joint
# (docs/diagnosis.md), a running estimate of what changed at each joint (the RMA idea without a
# separate adaptation network). An agent with `observe: local` sees its own joints' residuals;
# `full` sees every joint's. Everything else is the learn preset's.
preset: learn_aware
description: The learn preset (25 Hz control, 4 s episodes) whose observation also carries each arm joint's momentum-observer residual.
task: grasp_lift
robot: panda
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
observation:
  extras: [residual]  # after the paper's layout: one value per arm joint [N·m]
