# Beyond the paper: two SAC agents as in two-sac, each with a centralized critic that also sees
# the other agent's action (the actors still see only the observation).
name: two-sac-joint-critic
description: Two SAC agents with joint-action (centralized) critics.
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    critic: joint_action
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    critic: joint_action
