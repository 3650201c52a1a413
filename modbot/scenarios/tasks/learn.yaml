# modbot's learnable grasp-and-lift preset (not the paper's): the paper's reward, controller and
# success rule (10 cm lift while grasped, off the table), with decisions at 25 Hz instead of the
# original code's 250 Hz: 20 physics substeps of 2 ms per control step, 100 steps = 4 s episodes.
# The paper's text says each of its 600 steps is "roughly 0.1 s"; only its code ran 4 ms steps,
# where γ = 0.99 is a 0.4 s horizon and i.i.d. exploration noise averages out (docs/training.md).
preset: learn
description: The paper's task at 25 Hz control, 4 s episodes (modbot's learnable preset).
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
