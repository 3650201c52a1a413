name: swapped-wrist
description: The link after joint 6 is replaced by one 3 times heavier and 30 % longer; the controller does not know.
faults:
  - type: swapped_module
    params: {joint: panda_joint6, mass_scale: 3.0, length_scale: 1.3, controller_knows: false}
