# The grasp sweep's grid on the UR5 with the Franka hand (task preset learn_ur5): each arm joint
# locked, free, and weakened to k = 0.75 / 0.5 / 0.25, plus every two-joint lock pair, from the
# first step; 20 seeded episodes per cell.
name: grasp-ur5
description: Grasp and lift on the UR5 at 25 Hz, each joint × {locked, free, k = 0.75, 0.5, 0.25}, all lock pairs, 20 episodes.
preset: learn_ur5
episodes: 20
seed: 0
cells:
  - {type: locked_joint, joints: all}
  - {type: free_joint, joints: all}
  - {type: weak_motor, joints: all, param: scale, values: [0.75, 0.5, 0.25]}
  - {type: locked_joint, joints: all, pairs: true}
