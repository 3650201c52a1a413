# Franka Emika Panda from example-robot-data (real inertias; effort 87 / 12 N·m).
name: panda
urdf: example-robot-data:panda_description/urdf/panda.urdf
# The start pose of the paper's original code [rad]: [0, π/16, 0, −5π/6, 0, π − 0.2, π/4].
q0: [0.0, 0.19634954, 0.0, -2.61799388, 0.0, 2.94159265, 0.78539816]
base_position: [-0.56, 0.0, 0.912]  # on a pedestal beside the table [m]
joint_damping: 0.1       # simulated viscous friction [N·m·s/rad], compensated by the controller
joint_frictionloss: 0.0  # simulated Coulomb friction [N·m]
gripper:
  kp: 400.0          # finger position gain [N/m]
  kv: 10.0           # finger damping [N·s/m]
  force_limit: 40.0  # per finger [N]
