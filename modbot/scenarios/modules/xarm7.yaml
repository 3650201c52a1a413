# UFACTORY xArm7 of example-robot-data; its flange is link_eef (z out of the flange).
kind: arm
description: xArm7, 7 revolute joints (50 / 30 / 20 N·m), flange link_eef.
urdf: example-robot-data:xarm_description/urdf/xarm7.urdf
flange: link_eef
