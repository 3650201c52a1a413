name: encoder-bias-shoulder
description: Joint 2's encoder reads 0.15 rad too high from the start (the controller is unaffected).
faults:
  - type: encoder_bias
    params: {joint: panda_joint2, bias: 0.15}
