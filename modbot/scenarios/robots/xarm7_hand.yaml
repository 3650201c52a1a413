# The xArm7 of example-robot-data with the Franka hand on its flange, assembled from modules.
name: xarm7_hand
assembly:
  arm: xarm7
  tool: panda_hand
# Start pose [rad]: the grip point and hand orientation of the Panda's q0 (46 cm in front of
# the base, 9 cm above it, fingers down), found by damped least squares from a folded xArm7 pose.
q0: [0.1389, 0.2378, -0.1319, 0.7577, 0.0763, 0.3956, 0.7295]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
