name: swapped-forearm
description: The link after joint 4 is replaced by one 50 % heavier and 10 % longer; the controller does not know.
faults:
  - type: swapped_module
    params: {joint: panda_joint4, mass_scale: 1.5, length_scale: 1.1, controller_knows: false}
