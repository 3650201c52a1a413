# Beyond the paper: two-sac with centralized critics over the joint action.
name: two-sac-joint-critic
description: Two SAC agents whose critics see the joint action.
env: default
partition: two-sac-joint-critic
train: {steps: 2000000, checkpoint_every: 60000}
evaluation: {every: 30000, episodes: 20}
seed: 0
