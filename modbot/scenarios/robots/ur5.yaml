# Universal Robots UR5 from example-robot-data: an arm without a gripper (reach task only).
name: ur5
urdf: example-robot-data:ur_description/urdf/ur5_robot.urdf
q0: [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
base_position: [-0.56, 0.0, 0.912]
joint_damping: 0.1
joint_frictionloss: 0.0
