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
    modules = []
    if robot.assembly is not None:
        modules = [{"slot": m.slot, "name": m.name, "kind": m.kind, "file": str(m.source),
                    "joints": list(m.joints), "before_joint": m.at,
                    "mass": round(sum(robot.urdf.links[n].inertial.mass for n in m.links
                                      if robot.urdf.links[n].inertial is not None), 6)}
                   for m in robot.assembly.modules]
    return {
        "name": robot.name,
        "modules": modules,  # [] for a robot that is one URDF
        "urdf": str(robot.urdf.path),  # the robot file, for an assembly
        "joints": joints,
        "arm_joints": list(robot.arm_joints),
        "gripper_joints": list(robot.gripper_joints),
        "tip_link": robot.tip_link,
        "dynamics_check": compare_dynamics(model, robot, build_pinocchio(robot), states, seed),
    }
