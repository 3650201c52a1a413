# Ablation of grasp/two-sac (docs/results.md): at the original code's 250 Hz (task preset 'default': 2 substeps, 600-step episodes of 2.4 s).
name: grasp-two-sac-paper-timing
description: "grasp/two-sac at the original code's 250 Hz (task preset 'default': 2 substeps, 600-step episodes of 2.4 s)."
env: default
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
