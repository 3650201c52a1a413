"""Robot stage: a parsed URDF + robot spec → `Robot`, the one canonical joint order and its limits.

Every later index (qpos, qvel, actuator, observation slice, cluster slice) is derived from the
joint names fixed here: arm joints root → tip, then gripper joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from modbot.errors import UserError, did_you_mean
from modbot.robot.assembly import Assembly, build_assembly
from modbot.robot.sources import resolve_urdf
from modbot.robot.urdf import MOVABLE_TYPES, Joint, UrdfRobot, load_urdf
from modbot.spec.robot import DEFAULT_URDF, RobotSpec


@dataclass(frozen=True)
class Robot:
    spec: RobotSpec
    urdf: UrdfRobot
    arm_joints: tuple[str, ...]
    gripper_joints: tuple[str, ...]
    tip_link: str
    assembly: Assembly | None = None  # the modules it is made of, if it is an assembly

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Canonical order: arm (root → tip), then gripper."""
        return self.arm_joints + self.gripper_joints

    @property
    def n_arm(self) -> int:
        return len(self.arm_joints)

    @property
    def has_gripper(self) -> bool:
        return bool(self.gripper_joints)

    def joint(self, name: str) -> Joint:
        return self.urdf.joints[name]

    def _per_arm_joint(self, attr: str) -> np.ndarray:
        return np.array([getattr(self.joint(n), attr) for n in self.arm_joints], dtype=float)

    @cached_property
    def arm_lower(self) -> np.ndarray:  # [rad]
        return self._per_arm_joint("lower")

    @cached_property
    def arm_upper(self) -> np.ndarray:  # [rad]
        return self._per_arm_joint("upper")

    @cached_property
    def arm_effort(self) -> np.ndarray:  # [N·m]
        return self._per_arm_joint("effort")

    @cached_property
    def arm_velocity_limit(self) -> np.ndarray:  # [rad/s]
        return self._per_arm_joint("velocity")

    def _per_joint_setting(self, value: float | list[float] | None, urdf_attr: str,
                           key: str) -> np.ndarray:
        if value is None:
            return self._per_arm_joint(urdf_attr)
        if isinstance(value, list):
            if len(value) != self.n_arm:
                raise UserError(f"robot '{self.name}': {key} has {len(value)} values, "
                                f"the arm has {self.n_arm} joints {list(self.arm_joints)}.")
            return np.array(value, dtype=float)
        return np.full(self.n_arm, float(value))

    @cached_property
    def arm_damping(self) -> np.ndarray:
        """Simulated viscous joint friction [N·m·s/rad]."""
        return self._per_joint_setting(self.spec.joint_damping, "damping", "joint_damping")

    @cached_property
    def arm_frictionloss(self) -> np.ndarray:
        """Simulated Coulomb joint friction [N·m]."""
        return self._per_joint_setting(self.spec.joint_frictionloss, "friction",
                                       "joint_frictionloss")

    @cached_property
    def q0(self) -> np.ndarray:
        """Start pose of the arm [rad]."""
        if self.spec.q0 is None:
            return 0.5 * (self.arm_lower + self.arm_upper)
        q0 = np.array(self.spec.q0, dtype=float)
        if q0.shape != (self.n_arm,):
            raise UserError(f"robot '{self.name}': q0 has {q0.size} values, the arm has "
                            f"{self.n_arm} joints {list(self.arm_joints)}.")
        outside = [n for n, q, lo, hi in zip(self.arm_joints, q0, self.arm_lower, self.arm_upper)
                   if not lo <= q <= hi]
        if outside:
            raise UserError(f"robot '{self.name}': q0 is outside the joint limits of {outside}.")
        return q0

    def finger_signs(self) -> np.ndarray:
        """+1 per finger whose range is the first finger's, −1 per finger whose range is its
        mirror image (a finger that moves along the same axis the other way, as the Baxter
        gripper's right finger, [−u, 0] against [0, u]): one command drives them all."""
        first = self.joint(self.gripper_joints[0])
        signs = []
        for name in self.gripper_joints:
            joint = self.joint(name)
            if np.allclose([joint.lower, joint.upper], [first.lower, first.upper]):
                signs.append(1.0)
            elif np.allclose([joint.lower, joint.upper], [-first.upper, -first.lower]):
                signs.append(-1.0)
            else:
                raise UserError(f"robot '{self.name}': finger joint {name}'s range "
                                f"[{joint.lower}, {joint.upper}] is neither finger "
                                f"{first.name}'s [{first.lower}, {first.upper}] nor its mirror "
                                "image; one gripper command cannot drive both.")
        return np.array(signs)

    def gripper_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(open, closed) target of each gripper joint [m or rad]: the first finger's, and the
        same or its mirror for the others (`finger_signs`)."""
        first = self.joint(self.gripper_joints[0])
        g = self.spec.gripper
        open_pos = first.upper if g.open_position is None else g.open_position
        closed = first.lower if g.closed_position is None else g.closed_position
        for key, value in (("open_position", open_pos), ("closed_position", closed)):
            if not first.lower <= value <= first.upper:
                raise UserError(f"robot '{self.name}': key 'gripper.{key}': {value} is outside "
                                f"the finger joint {first.name}'s range [{first.lower}, "
                                f"{first.upper}].")
        signs = self.finger_signs()
        return open_pos * signs, closed * signs


def _movable(joint: Joint) -> bool:
    return joint.type in MOVABLE_TYPES


def _subtree_movable(urdf: UrdfRobot, joint_name: str) -> list[str]:
    """Movable joints at or below `joint_name`."""
    joint = urdf.joints[joint_name]
    out = [joint_name] if _movable(joint) else []
    for child in urdf.children[joint.child]:
        out += _subtree_movable(urdf, child)
    return out


def _detect_chain(urdf: UrdfRobot) -> tuple[list[str], list[str], str]:
    """Walk from the root while the movable tree does not branch; a branch of single prismatic
    (or mimic) joints at the end is the gripper."""
    arm: list[str] = []
    link = urdf.root
    last_arm_link = urdf.root
    while True:
        branches = [j for j in urdf.children[link] if _subtree_movable(urdf, j)]
        if not branches:
            return arm, [], last_arm_link
        if len(branches) == 1:
            joint = urdf.joints[branches[0]]
            if _movable(joint):
                arm.append(joint.name)
                last_arm_link = joint.child
            link = joint.child
            continue
        # Several movable sub-trees below `link`: a gripper if each is a single finger joint.
        fingers = [_subtree_movable(urdf, j) for j in branches]
        if all(len(f) == 1 for f in fingers):
            return arm, [f[0] for f in fingers], link
        raise UserError(
            f"{urdf.path}: no serial chain: link '{link}' branches into several moving sub-trees "
            f"({', '.join(branches)}). Name the chain with 'arm_joints' in the robot spec.")


def build_robot(spec: RobotSpec) -> Robot:
    """Load the URDF of `spec`, find the arm chain and the gripper, and check everything; an
    error names the robot file too where the spec came from one."""
    try:
        return _build_robot(spec)
    except UserError as err:
        if spec._source:
            raise UserError(f"{spec._source}: {err}") from None
        raise


def _build_robot(spec: RobotSpec) -> Robot:
    assembly = None
    arm_joints, gripper_joints, tip_link = spec.arm_joints, spec.gripper_joints, spec.tip_link
    if spec.assembly is not None:
        assembly = build_assembly(spec.assembly, spec.name, spec._source)
        urdf = assembly.urdf
        tool = [m for m in assembly.modules if m.kind == "tool"]
        if arm_joints is None:  # the modules say which joints are the arm's and the fingers'
            arm_joints = list(assembly.module("arm").joints)
            gripper_joints = list(tool[0].joints) if tool else None
        if tip_link is None:  # the tool's root link is the hand frame, else the flange
            tip_link = tool[0].links[0] if tool else assembly.flange
    else:
        urdf = load_urdf(resolve_urdf(spec.urdf or DEFAULT_URDF))
    unsupported = [j.name for j in urdf.joints.values() if j.type in ("continuous", "floating",
                                                                      "planar")]
    if unsupported:
        raise UserError(f"{urdf.path}: joints {unsupported} are continuous/floating/planar; modbot "
                        "supports serial chains of revolute and prismatic joints.")
    movable = [j.name for j in urdf.joints.values() if _movable(j)]
    if not movable:
        raise UserError(f"{urdf.path}: no revolute or prismatic joint: nothing to control.")
    for key, names in (("arm_joints", arm_joints), ("gripper_joints", gripper_joints)):
        for name in names or ():
            if name not in movable:
                raise UserError(f"robot '{spec.name}': {key} names '{name}', which is not a "
                                f"movable joint of {urdf.path.name}. {did_you_mean(name, movable)}")

    if arm_joints is None and gripper_joints is None:
        arm, gripper, tip = _detect_chain(urdf)
    else:
        gripper = list(gripper_joints or [])
        arm = list(arm_joints) if arm_joints else [n for n in movable if n not in gripper]
        tip = urdf.joints[arm[-1]].child
        # The arm must be one path from the root: each joint's parent link descends from the last.
        path = [j.name for j in urdf.joint_path(tip) if _movable(j)]
        if path != arm:
            raise UserError(f"robot '{spec.name}': arm_joints {arm} are not one serial chain "
                            f"from the root; the chain to '{tip}' is {path}.")
        if gripper:
            tip = urdf.joints[gripper[0]].parent
    if not arm:
        raise UserError(f"{urdf.path}: no serial arm chain found below the root link.")
    if tip_link is not None:
        if tip_link not in urdf.links:
            raise UserError(f"robot '{spec.name}': tip_link '{tip_link}' is not a link. "
                            f"{did_you_mean(tip_link, list(urdf.links))}")
        tip = tip_link
    for name in arm + gripper:
        joint = urdf.joints[name]
        if joint.effort <= 0:
            raise UserError(f"{urdf.path}: joint '{name}' has effort limit {joint.effort}; "
                            "a torque-controlled joint needs a positive <limit effort>.")
    robot = Robot(spec, urdf, tuple(arm), tuple(gripper), tip, assembly)
    # Validate every per-joint setting here, where an error gets the robot file's name.
    robot.q0, robot.arm_damping, robot.arm_frictionloss  # noqa: B018
    if robot.gripper_joints:
        robot.gripper_range()
    return robot
