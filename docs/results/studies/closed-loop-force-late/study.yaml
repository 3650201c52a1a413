# The closed loop of closed-loop.yaml (docs/diagnosis.md §5) with the diagnosis calibrated under
# the force contact model (docs/diagnosis.md §2: near the table and while holding, detection
# judges the residual less any force at the grip point); everything else as there.
#
#   modbot study run closed-loop-force --out runs/studies/closed-loop-force \
#       --adopt docs/results/studies/reproduce-learn/policies
#   modbot study report runs/studies/closed-loop-force
name: closed-loop-force
description: The closed loop with the force contact model - responding to faults on grasp-and-lift, two-agent against centralized SAC, 3 seeds each - none, oracle and diagnosed responses under weak motors at joints 3 and 5, from the start and mid-episode.
experiments:
  - grasp/two-sac
  - grasp/centralized-sac
seeds: [0, 1, 2]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
adaptation:
  faults: [weak-joint3, weak-joint5]
  agents: [affected]
  steps: 10000
  replay: fresh
  demonstrations: nominal
  evaluate_every: 5000
  eval_episodes: 20
closed_loop:
  faults: [weak-joint3, weak-joint5, weak-joint3-mid, weak-joint5-mid]
  responses: [none, oracle, diagnosed, oracle-late]
  episodes: 50
  seed: 1000000
  calibration_episodes: 50
  calibration_seed: 10000
  contact: force
