"""Config stage: the robot spec (which URDF, which joints, start pose, actuation, scene placement)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, PrivateAttr, field_validator, model_validator

from modbot.spec.base import StrictModel, read_yaml, resolve_scenario, validate
from modbot.spec.modules import AssemblySpec


class GripperSpec(StrictModel):
    """Mirrored parallel gripper: one command drives every gripper joint to the same target."""

    open_position: float | None = None  # [m] or [rad]; None → the joint's upper limit
    closed_position: float | None = None  # [m] or [rad]; None → the joint's lower limit
    start_position: float | None = None  # [m]; None → half open (as the original code)
    kp: float = Field(400.0, gt=0)  # position-actuator stiffness [N/m]
    kv: float = Field(10.0, ge=0)  # position-actuator damping [N·s/m]
    force_limit: float = Field(40.0, gt=0)  # per finger [N]; the Panda hand gives 70 N continuous


DEFAULT_URDF = "example-robot-data:panda_description/urdf/panda.urdf"


class RobotSpec(StrictModel):
    """A serial-chain manipulator built from a URDF. Every key has a sensible default."""

    name: str = "panda"
    # `example-robot-data:<path inside its robots/ folder>` or a file path; None → the Panda
    # (DEFAULT_URDF) unless the robot is an `assembly` of modules (scenarios/modules/).
    urdf: str | None = Field(None, min_length=1)
    assembly: AssemblySpec | None = None
    _source: str | None = PrivateAttr(None)  # the robot file it was read from, for errors
    # Overrides of the automatic chain detection (root → tip order for the arm).
    arm_joints: list[str] | None = None
    gripper_joints: list[str] | None = None
    tip_link: str | None = None  # the "hand" frame; None → where the gripper branches off
    # Grip point in the tip-link frame [m]; None → midpoint of the fingertip pads.
    grip_point: list[float] | None = Field(None, min_length=3, max_length=3)
    q0: list[float] | None = None  # start pose of the arm [rad]; None → mid-range
    base_position: list[float] = Field([-0.56, 0.0, 0.912], min_length=3, max_length=3)  # [m]
    # Simulated joint friction. None → the URDF <dynamics> values.
    joint_damping: float | list[float] | None = 0.1  # viscous [N·m·s/rad]
    joint_frictionloss: float | list[float] | None = 0.0  # Coulomb [N·m]
    armature: float = Field(0.0, ge=0)  # rotor inertia [kg·m²], same in MuJoCo and Pinocchio
    gripper: GripperSpec = GripperSpec()

    @field_validator("joint_damping", "joint_frictionloss")
    @classmethod
    def _not_negative(cls, value):
        values = value if isinstance(value, list) else [] if value is None else [value]
        if any(v < 0 for v in values):
            raise ValueError("friction cannot be negative: give one value ≥ 0 for every arm "
                             "joint, or a list with one per joint")
        return value

    @model_validator(mode="after")
    def _one_source(self) -> "RobotSpec":
        if self.assembly is not None and self.urdf is not None:
            raise ValueError("give either 'urdf' or 'assembly', not both")
        if self.assembly is not None and self.gripper_joints is not None:
            raise ValueError("an assembly's gripper joints are its tool module's "
                             "'finger_joints'; remove 'gripper_joints'")
        return self


def _module_path(value, folder: Path):
    """A module given by a relative path is read beside the robot file (from any folder)."""
    if isinstance(value, str) and (value.endswith((".yaml", ".yml")) or "/" in value) \
            and not Path(value).expanduser().is_absolute():
        return str((folder / value).resolve())
    return value


def load_robot_spec(name_or_path: str) -> RobotSpec:
    path = resolve_scenario(name_or_path, "robots")
    data = read_yaml(path)
    assembly = data.get("assembly")
    if isinstance(assembly, dict):
        assembly = dict(assembly)
        for key in ("arm", "tool"):
            if key in assembly:
                assembly[key] = _module_path(assembly[key], path.parent)
        if isinstance(assembly.get("links"), list):
            assembly["links"] = [
                {**link, "module": _module_path(link.get("module"), path.parent)}
                if isinstance(link, dict) else link for link in assembly["links"]]
        data = {**data, "assembly": assembly}
    spec = validate(RobotSpec, data, str(path))
    spec._source = str(path)
    return spec
