name: weak-elbow
description: Joint 4 (elbow) gives a quarter of its torque from the start.
faults:
  - type: weak_motor
    params: {joint: panda_joint4, scale: 0.25}
