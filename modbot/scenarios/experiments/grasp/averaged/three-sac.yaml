# grasp/three-sac with the averaged recipe of grasp/averaged/two-sac (the deployed policy is an
# exponential moving average of each actor's weights, docs/training.md), for the powered study's
# comparison of partitions on one recipe (issue 28).
name: grasp-three-sac-averaged
description: Three SAC agents (shoulder | elbow | wrist + gripper), local observations, learnable grasp-and-lift, deploying a moving average of each actor's weights.
env: learn
partition: three-sac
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
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
