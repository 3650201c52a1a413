name: locked-elbow-early
description: Joint 4 (elbow) locks at its angle 5 control steps into the episode, for good.
faults:
  - type: locked_joint
    params: {joint: panda_joint4}
    onset_step: 5
