# Re-adaptation on the learned grasp-and-lift policies (docs/results.md §8), as one study: three
# seeds each of the two-agent and the centralized systems, trained as in reproduce-learn, then
# each adapted 15 K env steps under three faults (joint 3 at a quarter of its torque, agent A's
# cluster; joint 5 at half, agent B's; the wrist module swapped for a heavier, longer one, B's)
# with only the affected agents and with all of them (the centralized run has one mode),
# continuing each run's own recipe: its replay buffers (`replay: keep`, so the runs are
# trained here, not adopted from policy copies without buffers) and its scripted-expert
# demonstrations recorded in the nominal env. 50 seeded evaluation episodes under the fault
# every 1.5 K steps, the same at every point and for every mode.
#
#   modbot study run adapt-grasp --out runs/studies/adapt-grasp
#   modbot study report runs/studies/adapt-grasp
#
# (docs/results/adapt-grasp/ was made before studies had adaptation tasks, by a script that ran
# `modbot adapt` per run with these settings on parents trained by an earlier recipe.)
name: adapt-grasp
description: Re-adaptation of two-agent and centralized grasp-and-lift SAC under weak-joint3, weak-joint5 and swapped-wrist, affected agents only against all, 3 seeds, 15 K steps continuing each run's buffers and demonstrations.
experiments:
  - grasp/two-sac
  - grasp/centralized-sac
seeds: [0, 1, 2]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
adaptation:
  faults: [weak-joint3, weak-joint5, swapped-wrist]
  agents: [affected, all]
  steps: 15000
  replay: keep
  demonstrations: nominal
  evaluate_every: 1500
  eval_episodes: 50
