# The paper's 'split-sac' configuration on modbot's default grasp-and-lift preset (the paper's
# equations with start-state noise), with the paper's training budget of 2 M steps.
name: split-sac
description: Paper configuration 'split-sac', 2 M steps, evaluated every 30 K steps on 20 episodes.
env: default
partition: split-sac
train:
  steps: 2000000
  checkpoint_every: 60000
evaluation:
  every: 30000
  episodes: 20
seed: 0
