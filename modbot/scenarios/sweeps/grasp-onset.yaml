# Mid-episode faults on the learnable grasp-and-lift: each arm joint locked, free or weakened to
# k = 0.5 from control step 15 (0.6 s into the 4 s episode, while the learned policies approach
# the cube: the shipped ones close on it at steps 19-24), 20 seeded episodes
# per cell; the tables add the recovery time (steps from the onset to the first grasp).
name: grasp-onset
description: Grasp and lift at 25 Hz, faults from step 15 (0.6 s), each joint × {locked, free, k = 0.5}, 20 episodes.
preset: learn
episodes: 20
seed: 0
onset_step: 15
cells:
  - {type: locked_joint, joints: all}
  - {type: free_joint, joints: all}
  - {type: weak_motor, joints: all, param: scale, values: [0.5]}
