# Transfer to an arm of another size (issue 26, docs/training.md "Arms of other sizes"): the
# UR5 with the Panda hand, its wrist-and-gripper agent B taken from the Panda policy of
# grasp/averaged/two-sac-local-wrist (shipped as modbot/examples/grasp-two-sac-local-wrist:
# joints 5-7 and the gripper, observing local) and frozen; its agent A (joints 1-3) trained here.
# Everything else is grasp/ur5/two-sac-local-wrist's.
name: grasp-ur5-two-sac-local-wrist-transfer
description: "grasp/ur5/two-sac-local-wrist with agent B reused, frozen, from the Panda's two-sac-local-wrist policy; only agent A trained on the UR5."
env: learn_ur5
partition: ur5-two-sac-local-wrist
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}  # a 5 K-update time constant
transfer: {run: grasp-two-sac-local-wrist, agents: [B], freeze: true}
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
