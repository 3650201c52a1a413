# A reconfiguration of an assembled robot (docs/modules.md): the link module before the elbow
# (panda_joint4 of robot panda_ext) is taken out and the 20 cm, 1.2 kg link put in, before the
# episode starts. The controller keeps the old assembly's model (an undetected swap).
name: swap-link-20cm
description: The extension link before panda_joint4 swapped for link-20cm (robot panda_ext), from the start.
faults:
  - type: module_swap
    params: {at: panda_joint4, module: link-20cm}
