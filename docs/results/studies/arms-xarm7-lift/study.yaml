# The xArm7 two-agent runs again, with the dense lift-height term: the same 5 seeds, budget,
# stop rule and final evaluation as arms-xarm7 (docs/results/studies/arms-xarm7), so that each
# seed compares with that study's grasp-xarm7-two-sac run of the same seed.
#
#   modbot study run arms-xarm7-lift --out runs/studies/arms-xarm7-lift --workers 2
#   modbot study report runs/studies/arms-xarm7-lift
name: arms-xarm7-lift
description: grasp/xarm7/two-sac with the dense lift-height term (reward.lift_height 1), seeds 0-4 of arms-xarm7.
experiments:
  - grasp/xarm7/two-sac-lift
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
