name: weak-joint3-mid
description: Joint 3 gives a quarter of its torque from control step 50 (mid-episode on the learn preset's 100 steps).
faults:
  - type: weak_motor
    params: {joint: panda_joint3, scale: 0.25}
    onset_step: 50
