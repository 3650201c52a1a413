# Ablation of grasp/two-sac (docs/results.md): without LayerNorm in the critics.
name: grasp-two-sac-no-layer-norm
description: "grasp/two-sac without LayerNorm in the critics."
env: learn
partition: two-sac
all_agents:
  preset: learn
  hyperparameters: {critic_layer_norm: false}
demonstrations: {episodes: 40, action_noise: 0.1, batch_share: 0.5}
train:
  steps: 50000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
evaluation:
  every: 5000
  episodes: 50
seed: 0
