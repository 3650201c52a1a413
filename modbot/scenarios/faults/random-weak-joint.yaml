name: random-weak-joint
description: One random arm joint weakens to a random 0-75 % of its torque at a random onset.
faults:
  - type: weak_motor
    params: {joint: panda_joint1, scale: 0.5}
    randomize:
      joint: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
      scale: [0.0, 0.75]
      onset_step: [0, 300]
