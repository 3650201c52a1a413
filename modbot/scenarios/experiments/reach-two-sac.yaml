# A cheap learning task: two SAC agents (joints 1-4 | joints 5-7 + gripper) on the reach task.
# Clearly beats a random policy within a few minutes on one core; the learning test uses it.
name: reach-two-sac
description: Two SAC agents learn to reach a target with the grip point.
env: reach
partition: reach-two-sac
train: {steps: 8000, checkpoint_every: 2000}
evaluation: {every: 1000, episodes: 10}
seed: 0
