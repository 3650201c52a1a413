name: free-shoulder
description: Joint 2's motor dies 100 steps into the episode; the joint swings freely.
faults:
  - type: free_joint
    params: {joint: panda_joint2}
    onset_step: 100
