# Rethink Robotics' electric parallel gripper of Baxter (example-robot-data's baxter.urdf, the
# left hand's): the sub-tree below left_gripper_base_link, two prismatic fingers of 0-2.08 cm
# each along the base's y axis (the right finger's range mirrored: one command drives both), the
# narrow extended fingers with paddle tips, box collision shapes. Fingers along the base's z, as
# the Franka hand's, so it mounts as the Franka hand does: turned −45° about the flange's z.
kind: tool
description: Baxter electric gripper, two mirrored prismatic fingers (0-2.1 cm each, paddle tips, 0.33 kg).
urdf: example-robot-data:baxter_description/urdf/baxter.urdf
root_link: left_gripper_base_link
finger_joints: [l_gripper_l_finger_joint, l_gripper_r_finger_joint]
mount: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, -0.785398163397]}
