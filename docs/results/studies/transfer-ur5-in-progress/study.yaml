# Issue 26: transfer to an arm of another size. The UR5 with the Panda hand (43 observed values
# against the Panda's 46): two-agent grasp-and-lift from scratch, with the Panda policy's agent
# B (observing local: 34 values on both arms) frozen, and with it trained on; seeds 0-2, the
# averaged recipe, the budget and stop rule of the other arms' studies. The Panda source is
# modbot/examples/grasp-two-sac-local-wrist (grasp/averaged/two-sac-local-wrist, seed 0), which
# must be shipped first.
#
#   modbot study run transfer-ur5 --out runs/studies/transfer-ur5 --workers 2
#   modbot study report runs/studies/transfer-ur5
name: transfer-ur5
description: The UR5 two-agent grasp-and-lift (B observing local) from scratch, with the Panda policy's agent B frozen, and with it trained on; seeds 0-2.
experiments:
  - grasp/ur5/two-sac-local-wrist
  - grasp/ur5/two-sac-local-wrist-transfer
  - grasp/ur5/two-sac-local-wrist-transfer-tuned
seeds: [0, 1, 2]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
run_order: seeds
compare:
  - [grasp-ur5-two-sac-local-wrist-transfer, grasp-ur5-two-sac-local-wrist]
  - [grasp-ur5-two-sac-local-wrist-transfer-tuned, grasp-ur5-two-sac-local-wrist]
