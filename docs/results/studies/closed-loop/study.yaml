# The closed loop measured (docs/diagnosis.md §5), as one study: for 3 seeds each of the
# two-agent and the centralized grasp-and-lift systems, adapt each run under weak-joint3 and
# weak-joint5 (10 K env steps, fresh buffers with the parent's nominal demonstrations), then
# evaluate each run under each fault from the start and from step 50 with --respond none,
# oracle and diagnosed on the same 50 seeded episodes (the diagnosis calibrated on 50 of the
# run's own nominal episodes, the library the run's own `affected` adaptations).
#
# The runs' settings are reproduce-learn's, so the reproduction study's committed policies can
# stand in for the trainings (`--adopt`: a finished run of the same experiment is copied, not
# retrained; nothing is written into that folder):
#
#   modbot study run closed-loop --out runs/studies/closed-loop \
#       --adopt docs/results/studies/reproduce-learn/policies
#   modbot study report runs/studies/closed-loop
#
# Without --adopt it trains the six runs first (hours on two cores). The episodes start at seed
# 1 000 000, as those of docs/diagnosis.md §5 (made with `modbot evaluate`'s default then).
name: closed-loop
description: Responding to faults on grasp-and-lift, two-agent against centralized SAC, 3 seeds each - none, oracle and diagnosed responses under weak motors at joints 3 and 5, from the start and mid-episode.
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
  responses: [none, oracle, diagnosed]
  episodes: 50
  seed: 1000000
  calibration_episodes: 50
  calibration_seed: 10000
