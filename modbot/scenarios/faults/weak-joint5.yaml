name: weak-joint5
description: Joint 5 (agent B's first joint) gives half its torque from the start.
faults:
  - type: weak_motor
    params: {joint: panda_joint5, scale: 0.5}
