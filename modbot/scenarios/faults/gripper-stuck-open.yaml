name: gripper-stuck-open
description: The gripper is stuck open.
faults:
  - type: gripper_failure
    params: {mode: stuck_open}
