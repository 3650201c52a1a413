name: weak-joint3
description: Joint 3 gives a quarter of its torque from the start.
faults:
  - type: weak_motor
    params: {joint: panda_joint3, scale: 0.25}
