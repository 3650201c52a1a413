# Beyond the paper: shoulder | elbow | wrist + gripper, three SAC agents on local observations.
name: three-sac
description: Three SAC agents with local observations and the others' previous actions.
env: default
partition: three-sac
train: {steps: 2000000, checkpoint_every: 60000}
evaluation: {every: 30000, episodes: 20}
seed: 0
