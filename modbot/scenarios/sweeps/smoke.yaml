# The smoke study's sweep: joint 4 locked (plus the nominal cell every sweep has), on the
# learnable grasp preset, 4 episodes per cell.
name: smoke
description: Joint 4 locked, 4 episodes per cell (and the nominal reference).
preset: learn
episodes: 4
seed: 0
cells:
  - {type: locked_joint, joints: [panda_joint4]}
