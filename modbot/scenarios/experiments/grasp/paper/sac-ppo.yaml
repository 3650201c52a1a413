# The paper's 'sac-ppo' configuration on modbot's learnable grasp-and-lift task preset ('learn':
# 25 Hz, 4 s episodes, the paper's reward and 10 cm success), for the reproduction study
# (scenarios/studies/reproduce-learn.yaml). Its learners keep their own hyper-parameter presets
# and learn without demonstrations: PPO and the meta-agent learn on-policy, and modbot mixes
# demonstrations into SAC batches only (docs/training.md).
name: grasp-sac-ppo
description: The paper's 'sac-ppo' on the learnable task preset without demonstrations (on-policy learners).
env: learn
partition: sac-ppo
train:
  steps: 150000
  checkpoint_every: 10000
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
