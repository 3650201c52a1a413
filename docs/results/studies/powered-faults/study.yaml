# Issue 28, item 3: the fault sweep of the grasp policies at 10 seeds per arm, with seed-level
# comparisons: the averaged-recipe two-agent and centralized policies of the powered study
# (its seeds 10-19, adopted from its output folder's policy copies where they are there, trained
# here where not), each under the grasp sweep's grid (every joint locked, free and weakened to
# k = 0.75 / 0.5 / 0.25, every pair of locks; 20 episodes per cell).
#
#   modbot study run powered-faults --out runs/studies/powered-faults \
#       --adopt runs/studies/powered/policies
#   modbot study report runs/studies/powered-faults
name: powered-faults
description: The grasp sweep grid on the powered study's averaged-recipe two-agent and centralized policies, seeds 10-19, compared at the level of training seeds.
experiments:
  - grasp/averaged/two-sac
  - grasp/averaged/centralized-sac
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
sweeps: [grasp]
run_order: seeds
compare:
  - [grasp-two-sac-averaged, grasp-centralized-sac-averaged]
