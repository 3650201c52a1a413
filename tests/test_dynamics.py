"""Pinocchio (the controller's model) against MuJoCo (the plant), and both against closed forms."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modbot.robot.chain import build_robot
from modbot.robot.dynamics import build_pinocchio
from modbot.sim.dynamics_check import compare_dynamics
from modbot.sim.indices import WorldIndex
from modbot.sim.world import build_world
from modbot.spec.robot import RobotSpec, load_robot_spec
from modbot.spec.scene import SceneSpec

ARMS = {
    "panda": load_robot_spec("panda"),
    "ur5": load_robot_spec("ur5"),
    "xarm7": load_robot_spec("xarm7"),
    "z1": RobotSpec(name="z1", urdf="example-robot-data:z1_description/urdf/z1.urdf", q0=None),
    "panda_with_armature": RobotSpec(armature=0.1, q0=None),
}


@pytest.mark.parametrize("name", list(ARMS))
def test_pinocchio_matches_mujoco(name):
    robot = build_robot(ARMS[name])
    model = build_world(robot, SceneSpec(), 0.002)
    check = compare_dynamics(model, robot, build_pinocchio(robot), states=100, seed=1)
    assert check["states"] == 100
    assert check["max_mass_matrix_error"] <= 1e-8
    assert check["max_bias_error"] <= 1e-8


# Two-link arm of tests/data/two_link.urdf (rotation about y, gravity along −z).
M1, L1, LC1, I1 = 2.0, 0.5, 0.25, 0.05
M2, LC2, I2 = 1.0, 0.2, 0.02
G = 9.81


def closed_form(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and C(q, q̇)q̇ + g(q) of a planar 2R arm, from the textbook Lagrangian."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    m22 = I2 + M2 * LC2**2
    h = M2 * L1 * LC2 * s2
    coriolis = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    # With the axis along +y, a positive angle turns +x towards −z: z = −l·sin(q).
    gravity = np.array([-(M1 * LC1 + M2 * L1) * G * np.cos(q[0]) - M2 * LC2 * G * np.cos(q[0] + q[1]),
                        -M2 * LC2 * G * np.cos(q[0] + q[1])])
    return np.array([[m11, m12], [m12, m22]]), coriolis + gravity


def test_two_link_arm_against_closed_form(data_dir):
    robot = build_robot(RobotSpec(name="two_link", urdf=str(data_dir / "two_link.urdf"), q0=None,
                                  joint_damping=0.0))
    model = build_world(robot, SceneSpec(), 0.002)
    pin_robot = build_pinocchio(robot)
    index = WorldIndex.build(model, robot)
    data = mujoco.MjData(model)
    full = np.zeros((model.nv, model.nv))
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        M_ref, bias_ref = closed_form(q, qd)
        np.testing.assert_allclose(pin_robot.mass_matrix(q), M_ref, atol=1e-10)
        np.testing.assert_allclose(pin_robot.bias(q, qd), bias_ref, atol=1e-10)
        data.qpos[index.arm_qpos], data.qvel[index.arm_qvel] = q, qd
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        np.testing.assert_allclose(full[np.ix_(index.arm_qvel, index.arm_qvel)], M_ref, atol=1e-10)
        np.testing.assert_allclose(data.qfrc_bias[index.arm_qvel], bias_ref, atol=1e-10)
