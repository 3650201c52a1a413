# A study small enough to run in about two minutes on two cores: the decentralized and the
# centralized grasp-and-lift experiments × two seeds at a tiny budget (nothing is learned in
# 1,000 steps: it checks the machinery), each trained run evaluated on 10 episodes and swept
# with one fault cell.
#
#   modbot study run smoke                       # local process pool, one worker per core
#   modbot study run smoke --backend ray         # the same on a private local Ray instance
#   modbot study report runs/studies/smoke
name: smoke
description: grasp two-sac vs centralized-sac, 2 seeds, 1,000 steps, one sweep cell.
experiments: [grasp/two-sac, grasp/centralized-sac]
seeds: [0, 1]
steps: 1000
overrides:
  demonstrations: {episodes: 4}
  train: {checkpoint_every: 500}
  evaluation: {every: 500, episodes: 5}
stop_when: {success_rate: 0.8, consecutive: 2}
evaluation: {episodes: 10}
sweeps: [smoke]
compare: [[grasp-two-sac, grasp-centralized-sac]]
