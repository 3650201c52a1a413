# Issue 26: the paper's task on another arm. Two-agent and centralized SAC (the averaged recipe,
# as grasp/averaged/ on the Panda) on the xArm7 carrying the Franka hand, 5 seeds each (3 at first, 2 added after seeds 1 and 2 of two-sac failed), the
# Panda studies' budget and stop rule, then the grasp sweep's grid on the xArm7's joints.
#
#   modbot study run arms-xarm7 --out runs/studies/arms-xarm7 --workers 2
#   modbot study report runs/studies/arms-xarm7
name: arms-xarm7
description: two-sac and centralized-sac (averaged recipe) on the xArm7 with the Franka hand, 5 seeds, 150 K-step budget, grasp sweep grid.
experiments:
  - grasp/xarm7/two-sac
  - grasp/xarm7/centralized-sac
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
sweeps: [grasp-xarm7]
run_order: seeds
compare:
  - [grasp-xarm7-two-sac, grasp-xarm7-centralized-sac]
