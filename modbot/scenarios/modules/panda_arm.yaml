# The Franka Emika Panda arm of example-robot-data without its hand: cut at the flange
# panda_link8, where the hand (module panda_hand) mounts.
kind: arm
description: Franka Panda, 7 revolute joints (87 / 12 N·m), flange panda_link8.
urdf: example-robot-data:panda_description/urdf/panda.urdf
flange: panda_link8
