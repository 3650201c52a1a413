# One SAC agent on the reach task, with the quick-learning preset (the reference for
# reach-two-sac, and the runner benchmark's subject).
name: reach-centralized-sac
description: One SAC agent on the reach task, quick-learning preset.
agents:
  all:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7, gripper]
    preset: fast
