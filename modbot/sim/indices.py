"""Sim stage: every MuJoCo address modbot uses, derived once from joint and element names.

Nothing else in modbot computes a qpos/qvel/actuator address.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from modbot.robot.chain import Robot
from modbot.sim.world import NAMES, body_name


def as_slice(indices) -> slice | np.ndarray:
    """Contiguous addresses as a slice: indexing MjData's (or any) array with it gives a view,
    where an index array gives a copy, three times slower on the hot paths."""
    indices = np.atleast_1d(np.asarray(indices, dtype=int))
    if indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices


@dataclass(frozen=True)
class WorldIndex:
    arm_qpos: np.ndarray  # qpos address of each arm joint (canonical order)
    arm_qvel: np.ndarray  # qvel (dof) address of each arm joint
    arm_actuator: np.ndarray  # motor actuator id of each arm joint
    gripper_qpos: np.ndarray
    gripper_qvel: np.ndarray
    gripper_actuator: np.ndarray
    robot_qvel: np.ndarray  # arm then gripper dofs: the rows/cols of M that belong to the robot
    cube_qpos: slice  # 7 values: position [m] then quaternion (w, x, y, z)
    cube_qvel: slice  # 6 values
    cube_body: int
    cube_geom: int
    table_geom: int
    tip_body: int
    grip_site: int
    pads: tuple[int, ...]  # fingertip pad geom ids (empty without a gripper)
    robot_geoms: np.ndarray  # every geom of a robot body

    @staticmethod
    def build(model: mujoco.MjModel, robot: Robot) -> "WorldIndex":
        def joint_ids(names):
            return [model.joint(n).id for n in names]

        arm, grip = joint_ids(robot.arm_joints), joint_ids(robot.gripper_joints)
        cube_joint = model.joint(NAMES.cube_joint)
        qadr, vadr = int(cube_joint.qposadr[0]), int(cube_joint.dofadr[0])
        pads = tuple(model.geom(n).id for n in (NAMES.left_pad, NAMES.right_pad)
                     if robot.has_gripper)
        robot_bodies = {model.body(body_name(name)).id for name in robot.urdf.links}
        robot_geoms = np.array([g for g in range(model.ngeom)
                                if model.geom_bodyid[g] in robot_bodies], dtype=int)
        ai = np.array
        return WorldIndex(
            arm_qpos=ai([model.jnt_qposadr[j] for j in arm], dtype=int),
            arm_qvel=ai([model.jnt_dofadr[j] for j in arm], dtype=int),
            arm_actuator=ai([model.actuator(f"motor_{n}").id for n in robot.arm_joints], dtype=int),
            gripper_qpos=ai([model.jnt_qposadr[j] for j in grip], dtype=int),
            gripper_qvel=ai([model.jnt_dofadr[j] for j in grip], dtype=int),
            gripper_actuator=ai([model.actuator(f"finger_{n}").id for n in robot.gripper_joints],
                                dtype=int),
            robot_qvel=ai([model.jnt_dofadr[j] for j in arm + grip], dtype=int),
            cube_qpos=slice(qadr, qadr + 7),
            cube_qvel=slice(vadr, vadr + 6),
            cube_body=model.body(NAMES.cube_body).id,
            cube_geom=model.geom(NAMES.cube_geom).id,
            table_geom=model.geom(NAMES.table_geom).id,
            tip_body=model.body(body_name(robot.tip_link)).id,
            grip_site=model.site(NAMES.grip_site).id,
            pads=pads,
            robot_geoms=robot_geoms,
        )
