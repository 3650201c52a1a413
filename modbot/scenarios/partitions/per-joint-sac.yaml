# Beyond the paper: one SAC agent per DoF (8 agents for the Panda), full observation.
name: per-joint-sac
description: One SAC agent per joint, and one for the gripper.
learners: independent
agents:
  j1: {joints: [panda_joint1]}
  j2: {joints: [panda_joint2]}
  j3: {joints: [panda_joint3]}
  j4: {joints: [panda_joint4]}
  j5: {joints: [panda_joint5]}
  j6: {joints: [panda_joint6]}
  j7: {joints: [panda_joint7]}
  gripper: {joints: [gripper]}
