# UFACTORY xArm7 from example-robot-data: 7 revolute joints, no gripper (reach task only).
name: xarm7
urdf: example-robot-data:xarm_description/urdf/xarm7.urdf
q0: [0.0, 0.0, 0.0, 1.2, 0.0, 1.2, 0.0]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
