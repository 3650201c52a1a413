# Two SAC agents on the xArm7 with the Franka hand, split as the Panda's: A = joints 1-4 |
# B = joints 5-7 and the gripper.
name: xarm7-two-sac
description: Two SAC agents on the xArm7, joints 1-4 | joints 5-7 + gripper.
learners: independent
agents:
  A:
    joints: [joint1, joint2, joint3, joint4]
    algorithm: sac
  B:
    joints: [joint5, joint6, joint7, gripper]
    algorithm: sac
