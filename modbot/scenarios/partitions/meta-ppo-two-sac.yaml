# Two SAC agents under a PPO meta-agent that, every 10 steps, weighs each agent's velocity
# commands by a factor in [0, 1] (docs/training.md defines it); all trained jointly.
name: meta-ppo-two-sac
description: A PPO meta-agent weighing two SAC agents' commands, trained jointly.
learners: independent
agents:
  A:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
    algorithm: sac
  B:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    algorithm: sac
meta:
  period: 10
