# For modbot bench faults: the motor-fault path (the motor map composed every control step)
# with nominal physics, so that its timing is the hook's own cost and nothing else.
name: bench-identity-motor
description: Joint 3's motor at scale 1.0 from the start (nominal physics through the motor-fault path).
faults:
  - type: weak_motor
    params: {joint: panda_joint3, scale: 1.0}
