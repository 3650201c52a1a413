# Issue 25's study: policies trained to expect faults (with and without the fault-aware
# observation) against policies trained on a healthy robot, two-agent and centralized, averaged
# recipe, 5 seeds each. Every run is evaluated
# nominally (final evaluation) and on the robust-held-out grid: the training family (weak joints
# 1, 2, 4, 6) and faults never seen in training (weak joints 3, 5, 7; locked joints), the same
# seeded episodes for every run, and under three held-out scenarios (a payload, the swapped
# wrist, weak joint 3 from mid-episode). Each in-training evaluation of the robust runs also scores them
# with every episode faulted (metrics.csv: success_rate_faulted).
#
#   modbot study run robust --out runs/studies/robust --workers 2
#   modbot study report runs/studies/robust
name: robust
description: Nominal, fault-randomized (weak motors on joints 1, 2, 4, 6) and fault-randomized with the residual observation, two-sac and centralized-sac, averaged recipe, 5 seeds, evaluated on held-out faults.
experiments:
  - grasp/averaged/two-sac
  - grasp/robust/two-sac
  - grasp/robust/two-sac-aware
  - grasp/averaged/centralized-sac
  - grasp/robust/centralized-sac
  - grasp/robust/centralized-sac-aware
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
sweeps: [robust-held-out]
# Held-out faults that are not per-joint grid cells: a payload on the hand, the swapped wrist
# module, and a weak joint 3 from mid-episode; zero-shot (no response), 50 seeded episodes each.
closed_loop: {faults: [payload, swapped-wrist, weak-joint3-mid], responses: [none], episodes: 50}
run_order: seeds
compare:
  - [grasp-two-sac-robust, grasp-two-sac-averaged]
  - [grasp-centralized-sac-robust, grasp-centralized-sac-averaged]
  - [grasp-two-sac-robust, grasp-centralized-sac-robust]
  - [grasp-two-sac-robust-aware, grasp-two-sac-robust]
  - [grasp-centralized-sac-robust-aware, grasp-centralized-sac-robust]
