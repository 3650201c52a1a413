experiment:
  name: split-sac
  description: Paper configuration 'split-sac', 2 M steps, evaluated every 30 K steps
    on 20 episodes.
  env: default
  env_overrides: {}
  partition: split-sac
  all_agents:
    preset: null
    hyperparameters: {}
  demonstrations: null
  train:
    steps: 600000
    checkpoint_every: 60000
    save_replay_buffers: true
    keep_checkpoints: 2
    trace_every_episodes: null
    stop_when: null
    sac_updates: separate
  evaluation:
    every: 30000
    episodes: 20
    seed: 1000000
    preset: null
  normalize_observations:
    enabled: true
    std_floor: 0.01
    clip: 5.0
  seed: 3
env:
  preset: default
  description: The paper's task and controller as written, with small start-state
    noise.
  task: grasp_lift
  robot:
    name: panda
    urdf: example-robot-data:panda_description/urdf/panda.urdf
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
  timing:
    physics_dt: 0.002
    substeps: 2
    episode_steps: 600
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
  name: split-sac
  description: One SAC learner, policy split into two 4-D heads.
  learners: split_head
  agents:
    A:
      joints:
      - panda_joint1
      - panda_joint2
      - panda_joint3
      - panda_joint4
      algorithm: sac
      preset: faithful
      hyperparameters: {}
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
      preset: faithful
      hyperparameters: {}
      observe: full
      observe_previous_actions: false
      reward_terms: {}
      critic: own_action
  meta: null
