# Two independent PPO learners (the paper's multi-agent run): agent A drives joints 1-4, agent B
# joints 5-7 and the gripper. Each sees the full observation, has its own actor, value function
# and rollout buffer; both get the shared env reward.
name: two-ppo
description: Two independent PPO agents (joints 1-4 | joints 5-7 + gripper).
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: ppo
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: ppo
