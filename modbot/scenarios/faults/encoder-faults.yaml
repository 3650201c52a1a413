name: encoder-faults
description: Noise on joint 1, a bias on joint 2, joint 3 stuck after 100 steps, dropouts on joint 4.
faults:
  - type: encoder_noise
    params: {joint: panda_joint1, angle_std: 0.02, velocity_std: 0.1}
  - type: encoder_bias
    params: {joint: panda_joint2, bias: 0.05}
  - type: encoder_stuck
    params: {joint: panda_joint3}
    onset_step: 100
  - type: encoder_dropout
    params: {joint: panda_joint4, probability: 0.3}
