"""URDF → robot: chain detection, golden facts of the MuJoCo build, and URDF user errors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modbot.errors import UserError
from modbot.robot.chain import build_robot
from modbot.robot.sources import example_robot_data_dir, resolve_urdf
from modbot.sim.world import build_world
from modbot.spec.robot import RobotSpec, load_robot_spec
from modbot.spec.scene import SceneSpec


def test_example_robot_data_is_found_through_the_installed_package():
    robots = example_robot_data_dir() / "robots"
    assert (robots / "panda_description" / "urdf" / "panda.urdf").is_file()


def test_panda_chain_and_gripper_are_detected():
    robot = build_robot(load_robot_spec("panda"))
    assert robot.arm_joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert robot.gripper_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert robot.tip_link == "panda_hand"
    np.testing.assert_allclose(robot.arm_effort, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(robot.q0, [0, np.pi / 16, 0, -5 * np.pi / 6, 0, np.pi - 0.2,
                                          np.pi / 4], atol=1e-7)


def test_panda_world_golden_facts():
    """Pinned facts of the URDF → MuJoCo build: change them only on purpose."""
    robot = build_robot(load_robot_spec("panda"))
    model = build_world(robot, SceneSpec(), 0.002)
    assert (model.nq, model.nv, model.nu) == (16, 15, 9)  # 9 robot dofs + cube free joint
    names = [model.joint(i).name for i in range(model.njnt)]
    assert names[:9] == list(robot.arm_joints + robot.gripper_joints)
    for name in robot.arm_joints:  # one torque motor per arm joint with the URDF effort limit
        act = model.actuator(f"motor_{name}")
        assert act.ctrlrange[1] == pytest.approx(robot.joint(name).effort)
    assert model.body("cube").mass[0] == pytest.approx(0.324)
    np.testing.assert_allclose(model.geom("cube").size, [0.03] * 3)
    np.testing.assert_allclose(model.geom("cube").friction, [0.95, 0.3, 0.1])
    total_robot_mass = sum(model.body(b).mass[0] for b in robot.urdf.links)
    urdf_mass = sum(l.inertial.mass for l in robot.urdf.links.values() if l.inertial)
    assert total_robot_mass == pytest.approx(urdf_mass)


def test_arm_without_gripper_builds(data_dir):
    robot = build_robot(load_robot_spec("ur5"))
    assert len(robot.arm_joints) == 6 and robot.gripper_joints == ()
    model = build_world(robot, SceneSpec(), 0.002)
    assert model.nu == 6


def test_user_urdf_by_path(data_dir):
    robot = build_robot(RobotSpec(name="two_link", urdf=str(data_dir / "two_link.urdf"), q0=None))
    assert robot.arm_joints == ("shoulder", "elbow")


@pytest.mark.parametrize("content, message", [
    (None, "not found"),
    ("<robot name='x'><link name='a'>", "not a valid XML"),
    ("<notrobot/>", "needs <robot>"),
    ("<robot name='x'><link name='a'/></robot>", "no revolute or prismatic joint"),
    ("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='b'/></joint></robot>", "child link 'b', which is not defined"),
])
def test_bad_urdf_gives_a_clear_error(tmp_path, content, message):
    path = tmp_path / "robot.urdf"
    if content is not None:
        path.write_text(content)
    with pytest.raises(UserError, match=message) as info:
        build_robot(RobotSpec(urdf=str(path), q0=None))
    assert str(path) in str(info.value)


def test_branching_urdf_is_not_a_serial_chain(data_dir):
    with pytest.raises(UserError, match="no serial chain"):
        build_robot(RobotSpec(urdf=str(data_dir / "branching.urdf"), q0=None))
    # Naming the chain explicitly works.
    robot = build_robot(RobotSpec(urdf=str(data_dir / "branching.urdf"), q0=None,
                                  arm_joints=["ja1", "ja2"], gripper_joints=[]))
    assert robot.arm_joints == ("ja1", "ja2")


def test_unknown_joint_name_lists_the_valid_ones():
    with pytest.raises(UserError, match="Valid choices:.*panda_joint1"):
        build_robot(RobotSpec(arm_joints=["panda_joint_1"], q0=None))


@pytest.mark.parametrize("text, message", [
    ("joint_damping: -1\n", "key 'joint_damping': friction cannot be negative"),
    ("joint_frictionloss: [0, 0, 0, 0, 0, 0, -0.5]\n",
     "key 'joint_frictionloss': friction cannot be negative"),
    ("joint_damping: [0.1, 0.1]\n", "joint_damping has 2 values, the arm has 7 joints"),
    ("gripper: {open_position: -5}\n",
     r"key 'gripper.open_position': -5.0 is outside the finger joint panda_finger_joint1's range"),
    ("gripper: {closed_position: 0.5}\n", "key 'gripper.closed_position': 0.5 is outside"),
])
def test_a_bad_robot_setting_names_the_robot_file_and_key(tmp_path, text, message):
    """Each is refused when the robot file is read, with the file's name: the per-joint
    settings are checked with the rest of the robot, not later when the sim first reads them."""
    from modbot.spec.robot import load_robot_spec

    path = tmp_path / "robot.yaml"
    path.write_text("name: p\n" + text)
    with pytest.raises(UserError, match=message) as err:
        build_robot(load_robot_spec(str(path)))
    assert str(err.value).startswith(str(path))


def test_q0_outside_limits_is_an_error():
    with pytest.raises(UserError, match="outside the joint limits"):
        build_robot(RobotSpec(q0=[0, 0, 0, 0, 0, 0, 0]))  # joint 4 upper limit is −0.07


def test_unknown_example_robot_data_path():
    with pytest.raises(UserError, match="Robot folders there"):
        resolve_urdf("example-robot-data:nope/robot.urdf")


def test_missing_mesh_is_reported(tmp_path, data_dir):
    text = (data_dir / "two_link.urdf").read_text().replace(
        '<box size="0.5 0.04 0.04"/>', '<mesh filename="missing.stl"/>')
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    robot = build_robot(RobotSpec(urdf=str(path), q0=None))
    with pytest.raises(UserError, match="missing.stl"):
        build_world(robot, SceneSpec(), 0.002)


def test_visual_collada_meshes_fall_back_to_collision_meshes():
    robot = build_robot(load_robot_spec("panda"))
    model = build_world(robot, SceneSpec(), 0.002)
    visual = [model.geom(g) for g in range(model.ngeom)
              if model.geom(g).name.startswith("panda_link1/visual")]
    assert visual and all(g.type[0] == mujoco.mjtGeom.mjGEOM_MESH for g in visual)
    assert all(g.contype[0] == 0 and g.conaffinity[0] == 0 for g in visual)
