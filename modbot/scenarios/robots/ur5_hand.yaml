# The UR5 of example-robot-data with the Franka hand on its flange, assembled from modules.
name: ur5_hand
assembly:
  arm: ur5
  tool: panda_hand
# Start pose [rad]: the grip point and hand orientation of the Panda's q0 (46 cm in front of
# the base, 9 cm above it, fingers down), found by damped least squares from a folded UR5 pose.
q0: [-0.2539, -1.5157, 2.2027, -2.3809, -1.5389, -1.0373]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
