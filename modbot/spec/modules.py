"""Config stage: modules (an arm, an extension link, a tool) and assemblies of them.

A module file lives in `scenarios/modules/` (or is given by path). An assembly names one arm
module, optional link modules inserted at named arm joints, and an optional tool module mounted
on the arm's flange. `modbot.robot.assembly` turns it into one URDF tree.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import Field

from modbot.errors import UserError
from modbot.spec.base import StrictModel, read_yaml, resolve_scenario, validate

Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Placement(StrictModel):
    """A rigid transform, as a URDF <origin>: translation [m], then fixed-axis roll-pitch-yaw [rad]."""

    xyz: Vector3 = [0.0, 0.0, 0.0]
    rpy: Vector3 = [0.0, 0.0, 0.0]


class ArmModule(StrictModel):
    """A serial-chain URDF cut at its flange: every link below `flange` is dropped, so that a
    tool module can take its place (the Panda cut at panda_link8 loses its hand)."""

    kind: Literal["arm"]
    description: str = ""
    urdf: str = Field(min_length=1)  # `example-robot-data:<path>` or a file path
    flange: str = Field(min_length=1)  # link the tool mounts on


class LinkModule(StrictModel):
    """An extension link: a rigid tube of `length` inserted just before an arm joint, along the
    direction its parent link already runs, so that everything from that joint on moves out."""

    kind: Literal["link"]
    description: str = ""
    length: float = Field(gt=0, le=2.0)  # [m]
    mass: float = Field(gt=0, le=50.0)  # [kg]
    radius: float = Field(0.04, gt=0, le=0.5)  # tube radius, for the shape and inertia [m]
    # Inertia about the centre of mass, in the link frame (ixx, iyy, izz, ixy, ixz, iyz) [kg·m²];
    # None → a solid cylinder of `radius`, `length` and `mass`.
    inertia: Annotated[list[float], Field(min_length=6, max_length=6)] | None = None


class ToolModule(StrictModel):
    """A gripper: the sub-tree of a URDF below `root_link`, with its two (or more) finger joints,
    mounted at `mount` in the arm's flange frame."""

    kind: Literal["tool"]
    description: str = ""
    urdf: str = Field(min_length=1)
    root_link: str = Field(min_length=1)
    finger_joints: list[str] = Field(min_length=2)
    mount: Placement = Placement()


Module = Union[ArmModule, LinkModule, ToolModule]
MODULE_CLASSES = {"arm": ArmModule, "link": LinkModule, "tool": ToolModule}


class LinkInsert(StrictModel):
    module: str = Field(min_length=1)  # a link module name or path
    at: str = Field(min_length=1)  # the arm joint it is inserted before
    # Direction of the tube in that joint's frame; None → the way the parent link already runs
    # to the joint (its origin offset), or the joint's axis where there is no offset.
    direction: Vector3 | None = None


class AssemblySpec(StrictModel):
    """A robot made of modules: `arm`, then `links` (in order), then `tool` on the flange."""

    arm: str = Field(min_length=1)  # an arm module name in scenarios/modules/ or a path
    links: list[LinkInsert] = []
    tool: str | None = None  # a tool module; None → an arm without a gripper
    tool_mount: Placement | None = None  # None → the tool module's own `mount`


KIND_OF_SLOT = {"arm": "arm", "tool": "tool", "links": "link"}


def load_module_file(name_or_path: str) -> tuple[Path, Module]:
    """A module file by name (scenarios/modules/) or path, validated by its `kind`."""
    path = resolve_scenario(name_or_path, "modules")
    data = read_yaml(path)
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in MODULE_CLASSES:
        raise UserError(f"{path}: key 'kind' must be one of {', '.join(MODULE_CLASSES)} "
                        f"(got {kind!r}).")
    return path, validate(MODULE_CLASSES[kind], data, str(path))


def load_module(name_or_path: str, slot: str, where: str):
    """The module named by an assembly's `slot` ('arm', 'tool' or 'links'); `where` names the
    robot file and key for errors. A module of the wrong kind is refused by name."""
    path, module = load_module_file(name_or_path)
    if module.kind != KIND_OF_SLOT[slot]:
        raise UserError(f"{where}: module '{name_or_path}' ({path}) is a {module.kind} module; "
                        f"key '{slot}' takes a {KIND_OF_SLOT[slot]} module.")
    return path, module
