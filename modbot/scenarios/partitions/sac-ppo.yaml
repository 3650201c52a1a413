# One SAC agent (joints 1-4) and one PPO agent (joints 5-7 + gripper), independent learners.
name: sac-ppo
description: SAC on joints 1-4, PPO on joints 5-7 + gripper.
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: sac
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: ppo
