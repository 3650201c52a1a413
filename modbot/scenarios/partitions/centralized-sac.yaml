# One SAC agent drives all 8 DoFs (the centralized baseline, reference [33] of the paper).
name: centralized-sac
description: One SAC agent, all joints and the gripper.
agents:
  all:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: sac
