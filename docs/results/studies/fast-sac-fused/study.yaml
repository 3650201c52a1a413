# Issue 23's learning check for the written-out stacked SAC update: grasp/averaged/two-sac with
# the stability study's budget, stop rule, seeds and final evaluation, so that its steps to 80 %
# compare seed by seed with docs/results/studies/stability (made with the autograd stacked
# update) and its wall time to 80 % with that study's.
#
#   modbot study run fast-sac --out runs/studies/fast-sac --workers 2
#   modbot study report runs/studies/fast-sac
name: fast-sac
description: grasp/averaged/two-sac on the written-out stacked SAC update, the stability study's 5 seeds, budget and stop rule.
experiments:
  - grasp/averaged/two-sac
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
