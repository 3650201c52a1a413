# grasp/averaged/two-sac trained to expect faults (issue 25): half of its training episodes run
# the training family (a weak motor on one of joints 1, 2, 4, 6, random severity and onset);
# every evaluation also scores the policy with every episode faulted. Held-out faults for
# testing: scenarios/sweeps/robust-held-out.yaml (joints 3, 5, 7 weak, any joint locked).
name: grasp-two-sac-robust
description: Two independent SAC agents (the paper's A = joints 1-4 | B = joints 5-7 + gripper), learnable grasp-and-lift, deploying a moving average of each actor's weights, trained with a weak motor on one of joints 1, 2, 4, 6 in half of its episodes.
env: learn
partition: two-sac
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
  # Fault-randomized training (docs/faults.md): half the episodes under the training family.
  faults: {scenario: weak-train-family, probability: 0.5}
  # Stop once 5 evaluations in a row (25 K steps) reach 80 %: the goal, shown to hold.
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
