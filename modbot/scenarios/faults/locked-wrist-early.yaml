name: locked-wrist-early
description: Joint 6 (wrist) locks at its angle 10 control steps into the episode, for good.
faults:
  - type: locked_joint
    params: {joint: panda_joint6}
    onset_step: 10
