name: gripper-weak
description: The fingers give 20 % of their force.
faults:
  - type: gripper_failure
    params: {mode: weak, scale: 0.2}
