# grasp/averaged/two-sac with agent B (joints 5-7 + gripper) observing `local` (partition
# two-sac-local-wrist): its input is then the same 34 values on the UR5 with the same hand, so
# this run's B can be transferred there (grasp/ur5/two-sac-local-wrist-transfer). Everything
# else is grasp/averaged/two-sac's.
name: grasp-two-sac-local-wrist
description: "grasp/averaged/two-sac with agent B observing its own joints and the task only (partition two-sac-local-wrist), the source of the transfer to the UR5."
env: learn
partition: two-sac-local-wrist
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
