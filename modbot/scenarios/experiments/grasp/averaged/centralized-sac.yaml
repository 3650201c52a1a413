# grasp/centralized-sac with one switch added: the deployed policy (evaluations, saved policy, ONNX) is
# an exponential moving average of each actor's weights (SAC `actor_average_tau`, docs/training.md),
# for issue 10's "stay >= 80 %" goal. Training itself is unchanged: every evaluation also scores the
# current weights (metrics.csv: success_rate_current_actor), a paired reference within each run.
name: grasp-centralized-sac-averaged
description: One SAC agent over all 8 DoFs (the centralized baseline), learnable grasp-and-lift, deploying a moving average of each actor's weights.
env: learn
partition: centralized-sac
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
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
