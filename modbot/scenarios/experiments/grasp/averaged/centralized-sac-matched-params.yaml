# A compute-matched baseline (issue 28): grasp/averaged/centralized-sac with as many parameters
# as two-sac's two agents together: hidden layers of 97 instead of 64 (46,287 actor and critic
# parameters against two-sac's 46,356; centralized-sac has 24,210).
name: grasp-centralized-sac-matched-params
description: One SAC agent over all 8 DoFs with 2×97 networks (two-sac's parameter count), learnable grasp-and-lift, deploying a moving average of its actor's weights.
env: learn
partition: centralized-sac
all_agents:
  preset: learn
  hyperparameters: {net_arch: [97, 97], actor_average_tau: 0.0002}
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
