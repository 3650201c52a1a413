# A small sweep for checks: two joints, locked and weakened to k = 0.5, 2 episodes per cell.
name: quick
description: Joints 4 and 6 × {locked, k = 0.5}, 2 episodes per cell.
preset: default
episodes: 2
seed: 0
cells:
  - {type: locked_joint, joints: [panda_joint4, panda_joint6]}
  - {type: weak_motor, joints: [panda_joint4, panda_joint6], param: scale, values: [0.5]}
