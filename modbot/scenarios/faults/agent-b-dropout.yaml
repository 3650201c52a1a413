name: agent-b-dropout
description: Agent B (joints 5-7 and the gripper) stops sending 150 steps into the episode.
faults:
  - type: agent_dropout
    params: {dofs: [panda_joint5, panda_joint6, panda_joint7, gripper], mode: zeros}
    onset_step: 150
