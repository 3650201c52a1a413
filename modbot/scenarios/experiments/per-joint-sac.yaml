# Beyond the paper: one SAC agent per DoF.
name: per-joint-sac
description: Eight SAC agents, one per DoF.
env: default
partition: per-joint-sac
train: {steps: 2000000, checkpoint_every: 60000}
evaluation: {every: 30000, episodes: 20}
seed: 0
