# The powered study's seeds 10-13 of two arms again, the same commit (e35e550) and machine: their
# policy copies were lost with a machine change; powered-faults adopts these. Their results must
# equal the powered study's rows (the same seed and config give the same numbers).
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
