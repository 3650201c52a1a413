name: weak-elbow-mid
description: Joint 4 (elbow) gives half of its torque from control step 50 (mid-episode on the learn preset's 100 steps).
faults:
  - type: weak_motor
    params: {joint: panda_joint4, scale: 0.5}
    onset_step: 50
