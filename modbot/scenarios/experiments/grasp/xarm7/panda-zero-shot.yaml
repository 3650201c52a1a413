# The shipped Panda two-agent policy on the xArm7 with the same hand, both agents transferred and
# frozen (docs/training.md "Transfer across robots"): its step-0 evaluation is the zero-shot
# success across robots. One training step, nothing trained.
#
#   modbot train grasp/xarm7/panda-zero-shot --out runs/panda-zero-shot
name: grasp-xarm7-panda-zero-shot
description: The shipped Panda two-agent policy evaluated on the xArm7 with the Panda hand, both agents frozen.
env: learn_xarm7
env_overrides:
  reward: {lift_height: 1.0}
partition: xarm7-two-sac
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}
transfer: {run: grasp-two-sac, agents: [A, B], freeze: true}
train: {steps: 1, checkpoint_every: 1}
evaluation: {every: 1, episodes: 50}
seed: 0
