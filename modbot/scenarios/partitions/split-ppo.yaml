# The paper's "decentralized single agent": one PPO learner whose policy has two 4-D output
# heads (joints 1-4; joints 5-7 + gripper). Mathematically the same as centralized-ppo
# (docs/training.md explains why); it exists to compare the two honestly.
name: split-ppo
description: One PPO learner, policy split into two 4-D heads.
learners: split_head
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: ppo
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: ppo
