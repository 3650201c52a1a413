name: torque-limit-wrist
description: Joint 5's torque limit drops from 12 to 4 N·m.
faults:
  - type: torque_limit
    params: {joint: panda_joint5, limit: 4.0}
