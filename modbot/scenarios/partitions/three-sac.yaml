# Beyond the paper: three clusters, shoulder | elbow | wrist + gripper, each its own SAC agent
# with a local observation and the other agents' previous actions.
name: three-sac
description: Three SAC agents (shoulder | elbow | wrist + gripper), local observations.
learners: independent
agents:
  shoulder:
    joints: [panda_joint1, panda_joint2]
    observe: local
    observe_previous_actions: true
  elbow:
    joints: [panda_joint3, panda_joint4]
    observe: local
    observe_previous_actions: true
  wrist:
    joints: [panda_joint5, panda_joint6, panda_joint7, gripper]
    observe: local
    observe_previous_actions: true
    reward_terms: {lift_grip: 2.0, grasp: 2.0}  # agent-specific emphasis on the grasp
