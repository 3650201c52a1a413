# Universal Robots UR5 of example-robot-data; its tool flange is tool0 (z out of the flange).
kind: arm
description: UR5, 6 revolute joints (150 / 28 N·m), flange tool0.
urdf: example-robot-data:ur_description/urdf/ur5_robot.urdf
flange: tool0
