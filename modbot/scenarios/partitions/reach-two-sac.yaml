# Two SAC agents on the reach task (a cheap learning check): joints 1-4 | joints 5-7 + gripper.
name: reach-two-sac
description: Two SAC agents on the reach task, tuned for quick learning.
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    preset: fast
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    preset: fast
