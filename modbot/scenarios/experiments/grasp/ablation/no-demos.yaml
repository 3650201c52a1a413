# Ablation of grasp/two-sac (docs/results.md): without demonstrations.
name: grasp-two-sac-no-demos
description: "grasp/two-sac without demonstrations."
env: learn
partition: two-sac
all_agents:
  preset: learn
train:
  steps: 50000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
evaluation:
  every: 5000
  episodes: 50
seed: 0
