# The paper's own preset ('default': 250 Hz control as its code ran, 600-step episodes, the
# paper's update ratio), its headline pair × 5 seeds at 600 K steps: the point where the paper
# reports decentralized single SAC's first success (docs/results.md).
#
#   modbot study run reproduce-paper --out runs/studies/reproduce-paper
name: reproduce-paper
description: The paper's split-sac and centralized-sac on its own preset, 5 seeds, 600 K steps.
experiments: [paper/split-sac, paper/centralized-sac]
seeds: [0, 1, 2, 3, 4]
steps: 600000
evaluation: {episodes: 100}
compare:
  - [split-sac, centralized-sac]
