# grasp/xarm7/two-sac with modbot's dense height term in the lift phase (reward.lift_height,
# docs/environment.md; 0 in the paper and in every shipped preset): the remedy to try for the
# grasp-and-hold plateau two of five xArm7 two-agent seeds stayed on (docs/results.md §11).
# Everything else is grasp/xarm7/two-sac's.
name: grasp-xarm7-two-sac-lift
description: grasp/xarm7/two-sac with a dense lift-height reward term (weight 1) in the lift phase.
env: learn_xarm7
env_overrides:
  reward: {lift_height: 1.0}
partition: xarm7-two-sac
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}  # a 5 K-update time constant
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  sac_updates: stacked
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
