# The Panda assembled from modules with a 10 cm, 0.6 kg extension link before joint 4 (the
# elbow): a reconfigured Panda, and the robot the module_swap scenarios act on.
name: panda_ext
assembly:
  arm: panda_arm
  links:
    - {module: link-10cm, at: panda_joint4}
  tool: panda_hand
q0: [0.0, 0.19634954, 0.0, -2.61799388, 0.0, 2.94159265, 0.78539816]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
