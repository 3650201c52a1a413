# The Panda assembled from modules: the panda_arm module and the panda_hand tool. It is the same
# robot as panda.yaml (tests/test_assembly.py checks M(q) and g(q) agree to rounding).
name: panda_modules
assembly:
  arm: panda_arm
  tool: panda_hand
q0: [0.0, 0.19634954, 0.0, -2.61799388, 0.0, 2.94159265, 0.78539816]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
gripper:
  kp: 400.0
  kv: 10.0
  force_limit: 40.0
