# The default sweep: each arm joint locked, free, and weakened to k = 0.75 / 0.5 / 0.25, plus
# every two-joint lock pair; 10 seeded episodes per cell on modbot's default preset.
name: default
description: Each joint × {locked, free, k = 0.75, 0.5, 0.25}, plus all two-joint lock pairs.
preset: default
episodes: 10
seed: 0
cells:
  - {type: locked_joint, joints: all}
  - {type: free_joint, joints: all}
  - {type: weak_motor, joints: all, param: scale, values: [0.75, 0.5, 0.25]}
  - {type: locked_joint, joints: all, pairs: true}
