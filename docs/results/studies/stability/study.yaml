# Issue 10's stability goal ("stay >= 80 % at every evaluation after reaching it, in every seed")
# with the actor-average switch: grasp/two-sac and grasp/centralized-sac, each deploying a moving
# average of its actors' weights, × 5 seeds, with the reproduction study's budget, stop rule and
# final evaluation (scenarios/studies/reproduce-learn.yaml), so its tables compare with that one's.
# Every evaluation also scores the current (not averaged) weights: a paired reference in each run.
#
#   modbot study run stability --out runs/studies/stability --workers 2
#   modbot study report runs/studies/stability
name: stability
description: grasp/two-sac and grasp/centralized-sac deploying a moving average of each actor's weights, 5 seeds, reproduce-learn's budget and stop rule.
experiments:
  - grasp/averaged/two-sac
  - grasp/averaged/centralized-sac
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
compare:
  - [grasp-two-sac-averaged, grasp-centralized-sac-averaged]
