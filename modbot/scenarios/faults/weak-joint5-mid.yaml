name: weak-joint5-mid
description: Joint 5 gives half of its torque from control step 50 (mid-episode on the learn preset's 100 steps).
faults:
  - type: weak_motor
    params: {joint: panda_joint5, scale: 0.5}
    onset_step: 50
