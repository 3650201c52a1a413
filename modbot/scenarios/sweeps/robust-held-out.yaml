# The robust experiments' evaluation grid (issue 25): the training family (weak joints 1, 2, 4, 6)
# and faults the policies never saw in training (weak joints 3, 5, 7; every joint locked), from
# the first step, 20 seeded episodes per cell, on the learnable grasp-and-lift preset.
name: robust-held-out
description: Grasp and lift at 25 Hz - weak joints 1/2/4/6 (trained on) and 3/5/7 (held out) at k = 0.5 and 0.25, every joint locked (held out), 20 episodes.
preset: learn
episodes: 20
seed: 0
cells:
  - {type: weak_motor, joints: [panda_joint1, panda_joint2, panda_joint4, panda_joint6], param: scale, values: [0.5, 0.25]}
  - {type: weak_motor, joints: [panda_joint3, panda_joint5, panda_joint7], param: scale, values: [0.5, 0.25]}
  - {type: locked_joint, joints: all}
