"""Robot stage report: what modbot made of a URDF (joints, chain, gripper) and a dynamics check."""

from __future__ import annotations

from typing import Any

from modbot.robot.chain import build_robot
from modbot.robot.dynamics import build_pinocchio
from modbot.sim.dynamics_check import compare_dynamics
from modbot.sim.world import build_world
from modbot.spec.robot import RobotSpec
from modbot.spec.scene import SceneSpec


def robot_report(spec: RobotSpec, states: int = 100, seed: int = 0) -> dict[str, Any]:
    """The `modbot robot show` contract: name, joints, arm/gripper joints, dynamics_check."""
    robot = build_robot(spec)
    model = build_world(robot, SceneSpec(), timestep=0.002)
    joints = [{"name": j.name, "type": j.type, "lower": j.lower, "upper": j.upper,
               "velocity": j.velocity, "effort": j.effort}
              for j in robot.urdf.joints.values() if j.type != "fixed"]
    return {
        "name": robot.name,
        "urdf": str(robot.urdf.path),
        "joints": joints,
        "arm_joints": list(robot.arm_joints),
        "gripper_joints": list(robot.gripper_joints),
        "tip_link": robot.tip_link,
        "dynamics_check": compare_dynamics(model, robot, build_pinocchio(robot), states, seed),
    }
