# ur5-two-sac with agent B (the wrist, joints 4-6, and the gripper) observing `local`, as in the
# Panda's two-sac-local-wrist: B's input has the same 34 values on both arms, so the Panda's B
# can be transferred to the UR5.
name: ur5-two-sac-local-wrist
description: Two SAC agents on the UR5, joints 1-3 | joints 4-6 + gripper, B observing its own joints and the task only.
learners: independent
agents:
  A:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint]
    algorithm: sac
  B:
    joints: [wrist_1_joint, wrist_2_joint, wrist_3_joint, gripper]
    algorithm: sac
    observe: local
