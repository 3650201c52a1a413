# Transfer across robots (issue 26, item 3): is the xArm7's grasp-and-lift learned faster when
# its wrist-and-gripper agent B is the shipped Panda policy's (the same Panda hand on both arms),
# frozen or trained on, than with both agents from scratch? Steps to 80 % of the three arms on the
# same seeds, budget, stop rule and final evaluation (the from-scratch arm is arms-xarm7-lift's
# experiment, rerun here at the same commit).
#
#   modbot study run transfer-xarm7 --out runs/studies/transfer-xarm7 --workers 2
#   modbot study report runs/studies/transfer-xarm7
name: transfer-xarm7
description: The xArm7 two-agent grasp-and-lift from scratch, with the Panda policy's agent B frozen, and with it trained on; seeds 0-2.
experiments:
  - grasp/xarm7/two-sac-lift
  - grasp/xarm7/two-sac-lift-transfer
  - grasp/xarm7/two-sac-lift-transfer-tuned
seeds: [0, 1, 2]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
run_order: seeds
compare:
  - [grasp-xarm7-two-sac-lift-transfer, grasp-xarm7-two-sac-lift]
  - [grasp-xarm7-two-sac-lift-transfer-tuned, grasp-xarm7-two-sac-lift]
