# Two independent SAC learners (the paper's multi-agent run): agent A drives joints 1-4, agent B
# joints 5-7 and the gripper. Each sees the full observation, has its own actor, twin critics
# over its own 4-D action, temperature and buffer; both get the shared env reward.
name: two-sac
description: Two independent SAC agents (joints 1-4 | joints 5-7 + gripper).
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: sac
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: sac
