# Transfer across robots (issue 26, docs/training.md "Transfer across robots"): the xArm7 with the
# Panda hand, its wrist-and-gripper agent B taken from the shipped Panda policy
# (modbot/examples/grasp-two-sac: the Panda's joints 5-7 and gripper) and frozen, its agent A
# (joints 1-4) trained there. The run observes with the Panda run's statistics, frozen. Everything
# else is grasp/xarm7/two-sac-lift's, the from-scratch reference of scenarios/studies/transfer-xarm7.yaml.
name: grasp-xarm7-two-sac-lift-transfer
description: grasp/xarm7/two-sac-lift with agent B reused, frozen, from the shipped Panda two-agent policy; only agent A trained on the xArm7.
env: learn_xarm7
env_overrides:
  reward: {lift_height: 1.0}
partition: xarm7-two-sac
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}  # a 5 K-update time constant
transfer: {run: grasp-two-sac, agents: [B], freeze: true}
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
