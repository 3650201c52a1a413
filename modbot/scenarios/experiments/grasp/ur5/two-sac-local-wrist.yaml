# grasp/ur5/two-sac with agent B (the wrist, joints 4-6, and the gripper) observing `local`
# (partition ur5-two-sac-local-wrist): the from-scratch reference of the UR5 transfer study
# (scenarios/studies/transfer-ur5.yaml). Everything else is grasp/ur5/two-sac's.
name: grasp-ur5-two-sac-local-wrist
description: "grasp/ur5/two-sac with agent B observing its own joints and the task only, from scratch."
env: learn_ur5
partition: ur5-two-sac-local-wrist
all_agents:
  preset: learn
  hyperparameters: {actor_average_tau: 0.0002}  # a 5 K-update time constant
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
