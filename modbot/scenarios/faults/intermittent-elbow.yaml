name: intermittent-elbow
description: Joint 4's motor is on half of every 20 steps.
faults:
  - type: intermittent_motor
    params: {joint: panda_joint4, mode: duty, duty: 0.5, period_steps: 20}
