# The Franka hand as a module of its own: the sub-tree of panda.urdf below panda_hand (hand,
# two prismatic fingers, 0-4 cm each), mounted as on the Panda: turned −45° about the flange's z.
kind: tool
description: Franka hand, two mirrored prismatic fingers (0.73 kg with fingers).
urdf: example-robot-data:panda_description/urdf/panda.urdf
root_link: panda_hand
finger_joints: [panda_finger_joint1, panda_finger_joint2]
mount: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, -0.785398163397]}
