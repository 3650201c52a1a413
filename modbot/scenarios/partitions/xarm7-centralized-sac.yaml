# One SAC agent drives all 8 DoFs of the xArm7 with the Franka hand (the centralized baseline).
name: xarm7-centralized-sac
description: One SAC agent, all xArm7 joints and the gripper.
agents:
  all:
    joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7, gripper]
    algorithm: sac
