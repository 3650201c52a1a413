# The paper's own preset ('default': 250 Hz control as its code ran, 600-step episodes, the
# paper's update ratio), its headline pair × 5 seeds at 600 K steps: the point where the paper
# reports decentralized single SAC's first success (docs/results.md).
#
# Runs go seed by seed (both experiments' seed 0, then both seed 1, ...), so that a study cut
# short still holds pairs (15-25 minutes per run on the 2-core machine of docs/results.md §9).
#
#   modbot study run reproduce-paper --out runs/studies/reproduce-paper
name: reproduce-paper
description: The paper's split-sac and centralized-sac on its own preset, 5 seeds, 600 K steps.
experiments: [paper/split-sac, paper/centralized-sac]
seeds: [0, 1, 2, 3, 4]
steps: 600000
evaluation: {episodes: 100}
run_order: seeds
compare:
  - [split-sac, centralized-sac]
