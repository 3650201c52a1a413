# The paper's 'split-sac' configuration on modbot's learnable grasp-and-lift, with the same switches
# as grasp/two-sac (25 Hz task preset 'learn', SAC preset 'learn', 40 scripted-expert episodes
# as half of every batch), for the reproduction study (scenarios/studies/reproduce-learn.yaml).
name: grasp-split-sac
description: The paper's 'split-sac' on the learnable grasp-and-lift (same switches as grasp/two-sac).
env: learn
partition: split-sac
all_agents:
  preset: learn
demonstrations:
  episodes: 40
  action_noise: 0.1
  batch_share: 0.5
train:
  steps: 150000
  checkpoint_every: 10000
  sac_updates: separate  # each agent's own update (modbot 0.1: SB3's, as the committed results were made)
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
