# The paper's 'sac-ppo' configuration on modbot's default grasp-and-lift preset (the paper's
# equations with start-state noise), with the paper's training budget of 2 M steps.
name: sac-ppo
description: Paper configuration 'sac-ppo', 2 M steps, evaluated every 30 K steps on 20 episodes.
env: default
partition: sac-ppo
train:
  steps: 2000000
  checkpoint_every: 60000
evaluation:
  every: 30000
  episodes: 20
seed: 0
