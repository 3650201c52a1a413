# A compute-matched baseline (issue 28): grasp/averaged/centralized-sac with as many gradient
# updates per env step as two-sac makes in total (two agents × 1 = 2). The averaged actor's tau
# is halved, so that its time constant in env steps (5 K) stays that of the other systems.
name: grasp-centralized-sac-matched-updates
description: One SAC agent over all 8 DoFs taking 2 gradient steps per env step (two-sac's total), learnable grasp-and-lift, deploying a moving average of its actor's weights.
env: learn
partition: centralized-sac
all_agents:
  preset: learn
  hyperparameters: {gradient_steps: 2, actor_average_tau: 0.0001}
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
