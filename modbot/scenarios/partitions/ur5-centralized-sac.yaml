# One SAC agent drives all 7 DoFs of the UR5 with the Franka hand (the centralized baseline).
name: ur5-centralized-sac
description: One SAC agent, all UR5 joints and the gripper.
agents:
  all:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint, gripper]
    algorithm: sac
