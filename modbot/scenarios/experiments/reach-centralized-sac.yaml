# One SAC agent on the reach task: the reference for reach-two-sac.
name: reach-centralized-sac
description: One SAC agent learns to reach a target with the grip point.
env: reach
partition: reach-centralized-sac
train: {steps: 8000, checkpoint_every: 2000}
evaluation: {every: 1000, episodes: 10}
seed: 0
