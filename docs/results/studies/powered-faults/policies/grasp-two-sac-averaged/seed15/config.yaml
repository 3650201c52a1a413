experiment:
  name: grasp-two-sac-averaged
  description: Two independent SAC agents (the paper's A = joints 1-4 | B = joints
    5-7 + gripper), learnable grasp-and-lift, deploying a moving average of each actor's
    weights.
  env: learn
  env_overrides: {}
  partition: two-sac
  all_agents:
    preset: learn
    hyperparameters:
      actor_average_tau: 0.0002
  demonstrations:
    episodes: 40
    action_noise: 0.1
    batch_share: 0.5
    seed: 2000000
  train:
    steps: 150000
    checkpoint_every: 10000
    save_replay_buffers: true
    keep_checkpoints: 2
    trace_every_episodes: null
    stop_when:
      success_rate: 0.8
      consecutive: 5
    sac_updates: stacked
    faults: null
  evaluation:
    every: 5000
    episodes: 50
    seed: 1000000
    preset: null
  normalize_observations:
    enabled: true
    std_floor: 0.01
    clip: 5.0
  seed: 15
env:
  preset: learn
  description: The paper's task at 25 Hz control, 4 s episodes (modbot's learnable
    preset).
  task: grasp_lift
  robot:
    name: panda
    urdf: example-robot-data:panda_description/urdf/panda.urdf
    assembly: null
    arm_joints: null
    gripper_joints: null
    tip_link: null
    grip_point: null
    q0:
    - 0.0
    - 0.19634954
    - 0.0
    - -2.61799388
    - 0.0
    - 2.94159265
    - 0.78539816
    base_position:
    - -0.56
    - 0.0
    - 0.912
    joint_damping: 0.1
    joint_frictionloss: 0.0
    armature: 0.0
    gripper:
      open_position: null
      closed_position: null
      start_position: null
      kp: 400.0
      kv: 10.0
      force_limit: 40.0
  scene:
    table_height: 0.82
    table_size:
    - 0.8
    - 0.8
    - 0.05
    table_position:
    - 0.0
    - 0.0
    pedestal_xy:
    - -0.56
    - 0.0
    pedestal_height: 0.912
    cube_half_size: 0.03
    cube_mass: 0.324
    cube_friction:
    - 0.95
    - 0.3
    - 0.1
    pad_friction:
    - 1.0
    - 0.3
    - 0.1
    cube_offset_xy:
    - 0.11
    - 0.0
    noslip_iterations: 0
  controller:
    law: computed_torque
    kv: null
    velocity_scale: 1.0
    ramp: true
    friction:
      viscous: match
      coulomb: match
      coulomb_velocity: 0.01
    backend: auto
    observer:
      enabled: true
      gain: 100.0
  timing:
    physics_dt: 0.002
    substeps: 20
    episode_steps: 100
  reward:
    reach_dist: 0.6
    reach_vel: 0.3
    reach_grip: 0.1
    lift_dist: 1.0
    lift_vel: 1.0
    lift_grip: 0.1
    grasp: 0.5
    success: 2.0
    dist_sharpness: 10.0
    vel_sharpness: 10.0
    vel_radius: 0.08
    phase_switch_distance: 0.025
  success:
    lift_height: 0.1
    require_grasp: true
    require_off_table: true
    reach_tolerance: 0.02
  start_noise:
    cube_xy: 0.02
    cube_yaw: 0.2
    joints: 0.02
    reach_target: 0.05
  observation:
    extras: []
  reach_height: 0.1
partition:
  name: two-sac
  description: Two independent SAC agents (joints 1-4 | joints 5-7 + gripper).
  learners: independent
  agents:
    A:
      joints:
      - panda_joint1
      - panda_joint2
      - panda_joint3
      - panda_joint4
      algorithm: sac
      preset: learn
      hyperparameters:
        actor_average_tau: 0.0002
      observe: full
      observe_previous_actions: false
      reward_terms: {}
      critic: own_action
    B:
      joints:
      - panda_joint5
      - panda_joint6
      - panda_joint7
      - gripper
      algorithm: sac
      preset: learn
      hyperparameters:
        actor_average_tau: 0.0002
      observe: full
      observe_previous_actions: false
      reward_terms: {}
      critic: own_action
  meta: null
