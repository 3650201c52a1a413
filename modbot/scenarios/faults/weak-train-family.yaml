name: weak-train-family
description: The training family of the robust experiments (issue 25) - one of joints 1, 2, 4, 6 weakens to 20-75 % of its torque, from the start to mid-episode (step 50 of the learn preset's 100); joints 3, 5 and 7 and every other fault kind are held out.
faults:
  - type: weak_motor
    params: {joint: panda_joint1, scale: 0.5}
    randomize:
      joint: [panda_joint1, panda_joint2, panda_joint4, panda_joint6]
      scale: [0.2, 0.75]
      onset_step: [0, 50]
