# grasp/averaged/two-sac on the xArm7 with the Franka hand (task preset learn_xarm7, partition
# xarm7-two-sac): the same recipe, budget, demonstrations and stop rule as on the Panda.
name: grasp-xarm7-two-sac
description: grasp/averaged/two-sac (the averaged recipe) on the xArm7 carrying the Franka hand.
env: learn_xarm7
partition: xarm7-two-sac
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
