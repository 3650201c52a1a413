# A one-seed pilot of the robust study (scenarios/studies/robust.yaml): does fault-randomized
# training still learn grasp-and-lift, and what does it do on the held-out grid, against the
# same seed trained nominally? One seed proves nothing about the systems; it checks the recipe.
#
#   modbot study run robust-pilot --out runs/studies/robust-pilot --workers 2
#   modbot study report runs/studies/robust-pilot
name: robust-pilot
description: One seed of grasp/averaged/two-sac and grasp/robust/two-sac, evaluated on the robust-held-out grid.
experiments:
  - grasp/averaged/two-sac
  - grasp/robust/two-sac
seeds: [0]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
sweeps: [robust-held-out]
