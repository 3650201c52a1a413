# The paper's 'meta-ppo-two-sac' configuration on modbot's default grasp-and-lift preset (the paper's
# equations with start-state noise), with the paper's training budget of 2 M steps.
name: meta-ppo-two-sac
description: Paper configuration 'meta-ppo-two-sac', 2 M steps, evaluated every 30 K steps on 20 episodes.
env: default
partition: meta-ppo-two-sac
train:
  steps: 2000000
  checkpoint_every: 60000
evaluation:
  every: 30000
  episodes: 20
seed: 0
