# Ablation of grasp/two-sac (docs/results.md): with the paper's update ratio: 8 gradient steps after each 100-step episode (1/12.5, the code ran 50 per 600).
name: grasp-two-sac-paper-updates
description: "grasp/two-sac with the paper's update ratio: 8 gradient steps after each 100-step episode (1/12.5, the code ran 50 per 600)."
env: learn
partition: two-sac
all_agents:
  preset: learn
  hyperparameters: {train_freq: 100, gradient_steps: 8}
demonstrations: {episodes: 40, action_noise: 0.1, batch_share: 0.5}
train:
  steps: 50000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
evaluation:
  every: 5000
  episodes: 50
seed: 0
