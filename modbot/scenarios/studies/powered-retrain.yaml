# The powered study's seeds 10-13 of two arms again, run from a checkout at e35e550 (the powered
# study's commit) on 2026-12-24: their policy copies were lost with a machine change, and
# powered-faults adopts these. They are new runs of the same seeds and settings, not copies: the
# first runs were made on another machine (docs/results/studies/powered/README.md).
name: powered-retrain
description: The powered study's two-sac and centralized runs, seeds 10-13, retrained for their policies.
experiments:
  - grasp/averaged/two-sac
  - grasp/averaged/centralized-sac
seeds: [10, 11, 12, 13]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
run_order: seeds
compare:
  - [grasp-two-sac-averaged, grasp-centralized-sac-averaged]
