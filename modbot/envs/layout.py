"""Env stage: the observation and action layouts, as named slices with units.

For the Panda this is exactly the 46-D layout of the paper's original code (docs/environment.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from modbot.robot.chain import Robot


@dataclass(frozen=True)
class Slice:
    name: str
    start: int
    stop: int
    unit: str
    description: str

    @property
    def size(self) -> int:
        return self.stop - self.start

    def as_slice(self) -> slice:
        return slice(self.start, self.stop)


def _stack(parts: list[tuple[str, int, str, str]]) -> tuple[Slice, ...]:
    out, start = [], 0
    for name, size, unit, description in parts:
        out.append(Slice(name, start, start + size, unit, description))
        start += size
    return tuple(out)


def observation_layout(robot: Robot, obj: str = "cube",
                       extras: tuple[str, ...] = ()) -> tuple[Slice, ...]:
    """Slices of the observation vector. `obj` names the object slot ('cube' or 'target')."""
    n, g = robot.n_arm, len(robot.gripper_joints)
    parts = [
        ("joint_sin", n, "1", "sin of each arm joint angle"),
        ("joint_cos", n, "1", "cos of each arm joint angle"),
        ("joint_vel", n, "rad/s", "arm joint velocities"),
        ("finger_pos", g, "m", "gripper joint positions"),
        ("hand_pos", 3, "m", f"origin of '{robot.tip_link}' in the world frame"),
        ("hand_quat", 4, "1 (x, y, z, w)", "orientation of the hand, world frame"),
        ("hand_linvel", 3, "m/s", "linear velocity of the hand origin, world frame"),
        ("hand_angvel", 3, "rad/s", "angular velocity of the hand, world frame"),
        (f"{obj}_pos", 3, "m", f"{obj} centre in the world frame"),
        (f"{obj}_quat", 4, "1 (x, y, z, w)", f"{obj} orientation, world frame"),
        (f"grip_minus_{obj}", 3, "m", f"grip point − {obj} centre, world frame"),
    ]
    descriptions = {"phase": "1 once the lift phase has latched, else 0",
                    "grasp": "1 while both fingertip pads touch the cube, else 0"}
    for e in extras:
        if e == "residual":
            parts.append((e, n, "N·m", "momentum-observer residual of each arm joint "
                                       "(docs/diagnosis.md)"))
        else:
            parts.append((e, 1, "1", descriptions[e]))
    return _stack([p for p in parts if p[1] > 0])


def action_layout(robot: Robot) -> tuple[Slice, ...]:
    parts = [(name, 1, "1 (× velocity_scale rad/s)", f"velocity reference of {name}")
             for name in robot.arm_joints]
    if robot.has_gripper:
        parts.append(("gripper", 1, "1", "mirrored finger command: +1 closes, −1 opens"))
    return _stack(parts)
