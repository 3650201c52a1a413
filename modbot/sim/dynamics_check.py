"""Sim stage check: MuJoCo's M(q) and bias force against Pinocchio's, at random robot states.

This is the contract behind `modbot robot show`'s `dynamics_check`: the plant (MuJoCo) and the
controller's model (Pinocchio) must describe the same robot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from modbot.robot.chain import Robot
from modbot.robot.dynamics import PinocchioRobot
from modbot.sim.indices import WorldIndex


def compare_dynamics(model: mujoco.MjModel, robot: Robot, pin_robot: PinocchioRobot,
                     states: int = 100, seed: int = 0) -> dict[str, float | int]:
    """Largest |M_mujoco − M_pinocchio| and |bias_mujoco − bias_pinocchio| over random states.

    Gravity is the same in both; the cube is far away and the robot's dofs come first in
    neither model's ordering assumptions (both are addressed by joint name).
    """
    rng = np.random.default_rng(seed)
    index = WorldIndex.build(model, robot)
    data = mujoco.MjData(model)
    lower = np.concatenate([robot.arm_lower, [robot.joint(n).lower for n in robot.gripper_joints]])
    upper = np.concatenate([robot.arm_upper, [robot.joint(n).upper for n in robot.gripper_joints]])
    qpos_adr = np.concatenate([index.arm_qpos, index.gripper_qpos])
    full_m = np.zeros((model.nv, model.nv))
    max_m_err = max_bias_err = 0.0
    for _ in range(states):
        q = rng.uniform(lower, upper)
        v = rng.uniform(-2.0, 2.0, size=q.size)
        data.qpos[qpos_adr] = q
        data.qvel[:] = 0.0
        data.qvel[index.robot_qvel] = v
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full_m)
        m_mj = full_m[np.ix_(index.robot_qvel, index.robot_qvel)]
        bias_mj = data.qfrc_bias[index.robot_qvel]
        max_m_err = max(max_m_err, float(np.max(np.abs(m_mj - pin_robot.mass_matrix(q)))))
        max_bias_err = max(max_bias_err, float(np.max(np.abs(bias_mj - pin_robot.bias(q, v)))))
    return {"states": states, "max_mass_matrix_error": max_m_err, "max_bias_error": max_bias_err}
