# Two SAC agents on the UR5 with the Franka hand: A = shoulder and elbow (joints 1-3) |
# B = the wrist (joints 4-6) and the gripper, the paper's split of arm and wrist.
name: ur5-two-sac
description: Two SAC agents on the UR5, joints 1-3 | joints 4-6 + gripper.
learners: independent
agents:
  A:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint]
    algorithm: sac
  B:
    joints: [wrist_1_joint, wrist_2_joint, wrist_3_joint, gripper]
    algorithm: sac
