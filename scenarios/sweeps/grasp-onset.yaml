# Mid-episode faults on the learnable grasp-and-lift: each arm joint locked, free or weakened to
# k = 0.5 from control step 40 (1.6 s into the 4 s episode, about when the policies close on the
# cube), 20 seeded episodes per cell; the tables add the recovery time after the onset.
name: grasp-onset
description: Grasp and lift at 25 Hz, faults from step 40 (1.6 s), each joint × {locked, free, k = 0.5}, 20 episodes.
preset: learn
episodes: 20
seed: 0
onset_step: 40
cells:
  - {type: locked_joint, joints: all}
  - {type: free_joint, joints: all}
  - {type: weak_motor, joints: all, param: scale, values: [0.5]}
