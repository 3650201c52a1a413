# two-sac with agent B (joints 5-7 and the gripper) observing `local`: its own joints, the
# gripper, the hand and the cube, not agent A's joints. Its input is then the same size on any
# arm whose wrist agent holds three joints and the same hand (the UR5's joints 4-6: partition
# ur5-two-sac-local-wrist), so that it can be transferred there (docs/training.md, "Transfer
# across robots").
name: two-sac-local-wrist
description: Two independent SAC agents (joints 1-4 | joints 5-7 + gripper), B observing its own joints and the task only.
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: sac
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: sac
    observe: local
