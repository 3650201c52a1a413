# modbot's learnable grasp-and-lift (issue: learned grasp-and-lift; docs/training.md): the paper's
# reward and 10 cm success at 25 Hz control (task preset 'learn'), SAC with one gradient step per
# env step and LayerNorm critics (SAC preset 'learn'), and 40 scripted-expert episodes making up
# half of every batch. Identical settings for grasp/two-sac, grasp/centralized-sac, grasp/three-sac
# (three-sac: a 300 K budget, the goal it is held to).
name: grasp-three-sac
description: Three SAC agents (shoulder | elbow | wrist + gripper), local observations, learnable grasp-and-lift.
env: learn
partition: three-sac
all_agents:
  preset: learn
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 300000
  checkpoint_every: 10000
  sac_updates: stacked  # all agents' gradient steps as one batched update (same computation)
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
