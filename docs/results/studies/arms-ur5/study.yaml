# Issue 26: the paper's task on another arm. Two-agent and centralized SAC (the averaged recipe,
# as grasp/averaged/ on the Panda) on the UR5 carrying the Franka hand, 3 seeds each, the
# Panda studies' budget and stop rule, then the grasp sweep's grid on the UR5's joints.
#
#   modbot study run arms-ur5 --out runs/studies/arms-ur5 --workers 2
#   modbot study report runs/studies/arms-ur5
name: arms-ur5
description: two-sac and centralized-sac (averaged recipe) on the UR5 with the Franka hand, 3 seeds, 150 K-step budget, grasp sweep grid.
experiments:
  - grasp/ur5/two-sac
  - grasp/ur5/centralized-sac
seeds: [0, 1, 2]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
sweeps: [grasp-ur5]
run_order: seeds
compare:
  - [grasp-ur5-two-sac, grasp-ur5-centralized-sac]
