name: locked-wrist
description: Joint 6 (wrist) locks at its angle 150-250 steps into the episode, for good.
faults:
  - type: locked_joint
    params: {joint: panda_joint6}
    onset_step: 200
    randomize: {onset_step: [150, 250]}
