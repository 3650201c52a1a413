# The paper's 'split-ppo' configuration on modbot's default grasp-and-lift preset (the paper's
# equations with start-state noise), with the paper's training budget of 2 M steps.
name: split-ppo
description: Paper configuration 'split-ppo', 2 M steps, evaluated every 30 K steps on 20 episodes.
env: default
partition: split-ppo
train:
  steps: 2000000
  checkpoint_every: 60000
evaluation:
  every: 30000
  episodes: 20
seed: 0
