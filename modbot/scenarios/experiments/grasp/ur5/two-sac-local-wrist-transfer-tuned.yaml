# grasp/ur5/two-sac-local-wrist-transfer with the transferred agent B trained on (freeze: false).
name: grasp-ur5-two-sac-local-wrist-transfer-tuned
description: "grasp/ur5/two-sac-local-wrist with agent B starting as the Panda's two-sac-local-wrist B and trained on; A from scratch."
env: learn_ur5
partition: ur5-two-sac-local-wrist
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}  # a 5 K-update time constant
transfer: {run: grasp-two-sac-local-wrist, agents: [B], freeze: false}
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  sac_updates: stacked  # as the from-scratch reference (the frozen variant updates A alone)
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
