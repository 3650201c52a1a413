# Ablation of grasp/two-sac (docs/results.md): with every switch (the reference of the ablation).
name: grasp-two-sac-full
description: "grasp/two-sac with every switch (the reference of the ablation)."
env: learn
partition: two-sac
all_agents:
  preset: learn
demonstrations: {episodes: 40, action_noise: 0.1, batch_share: 0.5}
train:
  steps: 50000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
evaluation:
  every: 5000
  episodes: 50
seed: 0
