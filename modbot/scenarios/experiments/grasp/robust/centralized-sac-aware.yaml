# grasp/robust/centralized-sac with the fault-aware observation (task preset learn_aware, issue 25):
# the same fault-randomized training, and every observation also carries each arm joint's
# momentum-observer residual, a running estimate of what changed at that joint.
name: grasp-centralized-sac-robust-aware
description: One SAC agent over all 8 DoFs (the centralized baseline), learnable grasp-and-lift, deploying a moving average of each actor's weights, trained with a weak motor on one of joints 1, 2, 4, 6 in half of its episodes, observing each joint's momentum-observer residual.
env: learn_aware  # the fault-aware observation: each joint's momentum-observer residual
partition: centralized-sac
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
