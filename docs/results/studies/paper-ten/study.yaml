# Issue 28, item 3: the two paper comparisons whose p at 5 seeds sat near 0.05-0.1 (the
# meta-agent against its control, p = 0.095; two-ppo against centralized-ppo, p = 0.056), at 10
# seeds, with reproduce-learn's settings, so that its committed seeds 0-4 are adopted and only
# seeds 5-9 train (about 20 runs of 5-10 minutes on one core):
#
#   modbot study run paper-ten --out runs/studies/paper-ten \
#       --adopt docs/results/studies/reproduce-learn/policies
#   modbot study report runs/studies/paper-ten
#
# reproduce-learn's runs updated each SAC agent separately (the default then), so this study
# does too. They were made by modbot 0.1, whose separate update was SB3's `SAC.train()`; run
# from a checkout of 0.1 (7c531ad) to keep seeds 5-9 on the same code, or note the mix.
name: paper-ten
description: The meta-agent against two SAC agents alone (faithful preset, no demonstrations) and two-ppo against centralized-ppo on the learnable grasp-and-lift, 10 seeds, reproduce-learn's settings (its seeds 0-4 adopted).
experiments:
  - grasp/paper/meta-ppo-two-sac
  - grasp/ablation/faithful-sac
  - grasp/paper/two-ppo
  - grasp/paper/centralized-ppo
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
overrides: {train: {sac_updates: separate}}
run_order: seeds
compare:
  - [grasp-meta-ppo-two-sac, grasp-two-sac-faithful]
  - [grasp-two-ppo, grasp-centralized-ppo]
