# The sweep of modbot bench faults: 4 joints × {locked, free, k = 0.5} + nominal, 16 episodes per cell.
name: bench
description: Four joints × {locked, free, k = 0.5}, 16 episodes per cell (benchmark).
preset: default
episodes: 16
seed: 0
cells:
  - {type: locked_joint, joints: [panda_joint1, panda_joint2, panda_joint4, panda_joint6]}
  - {type: free_joint, joints: [panda_joint1, panda_joint2, panda_joint4, panda_joint6]}
  - {type: weak_motor, joints: [panda_joint1, panda_joint2, panda_joint4, panda_joint6], param: scale, values: [0.5]}
