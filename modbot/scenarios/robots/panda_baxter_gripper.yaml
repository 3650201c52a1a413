# The Panda arm carrying Baxter's electric gripper instead of the Franka hand (a tool swap of
# panda_modules.yaml): the second gripper of modbot's module set.
name: panda_baxter_gripper
assembly:
  arm: panda_arm
  tool: baxter_gripper
q0: [0.0, 0.19634954, 0.0, -2.61799388, 0.0, 2.94159265, 0.78539816]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
gripper:
  kp: 400.0
  kv: 10.0
  force_limit: 40.0
