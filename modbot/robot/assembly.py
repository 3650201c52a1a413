"""Robot stage: an assembly of modules (arm, extension links, tool) → one URDF tree (`UrdfRobot`).

The composition is tree surgery on parsed URDF data, not text pasting: the arm is cut at its
flange, each extension link becomes a link and a fixed joint spliced in before its arm joint, and
the tool's sub-tree is re-rooted on the flange through a fixed mount joint. The MuJoCo builder
walks the result like any URDF; Pinocchio reads it written back as URDF XML (`to_urdf_xml`), so
`modbot robot show`'s dynamics check still compares two independent builders of one tree.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from modbot.errors import UserError, did_you_mean
from modbot.robot.sources import ERD_PREFIX, resolve_urdf
from modbot.robot.urdf import MOVABLE_TYPES, Geometry, Inertial, Joint, Link, UrdfRobot, load_urdf
from modbot.spec.robot import RobotSpec
from modbot.spec.modules import AssemblySpec, LinkModule, Placement, ToolModule, load_module


@dataclass(frozen=True)
class PlacedModule:
    """One module of an assembly, as placed: which slot, which file, which joints it carries."""

    slot: str  # "arm", "links[0]", ..., "tool"
    name: str  # as the assembly names it
    kind: str  # "arm" | "link" | "tool"
    source: Path  # the module file
    joints: tuple[str, ...]  # movable joints the module carries (a link carries none)
    at: str | None = None  # a link module: the arm joint it sits before
    links: tuple[str, ...] = ()  # URDF links the module contributed


@dataclass(frozen=True)
class Assembly:
    modules: tuple[PlacedModule, ...]
    urdf: UrdfRobot
    flange: str  # the arm's flange link, where the tool mounts

    def module(self, slot: str) -> PlacedModule:
        for m in self.modules:
            if m.slot == slot:
                return m
        raise KeyError(slot)


def _subtree(urdf: UrdfRobot, link: str) -> tuple[list[str], list[str]]:
    """Links at and below `link`, and the joints below it."""
    links, joints = [link], []
    for j in urdf.children[link]:
        joints.append(j)
        sub_links, sub_joints = _subtree(urdf, urdf.joints[j].child)
        links += sub_links
        joints += sub_joints
    return links, joints


def _module_urdf(path: Path, source: str) -> UrdfRobot:
    """The URDF a module file names; a relative path is read beside the module file."""
    if not source.startswith(ERD_PREFIX) and not Path(source).expanduser().is_absolute():
        source = str(path.parent / source)
    try:
        return load_urdf(resolve_urdf(source))
    except UserError as err:
        raise UserError(f"{path}: key 'urdf': {err}") from None


class _Builder:
    """Mutable link and joint tables while the assembly is put together."""

    def __init__(self, where: str):
        self.where = where
        self.links: dict[str, Link] = {}
        self.joints: dict[str, Joint] = {}

    def add(self, urdf: UrdfRobot, links: list[str], joints: list[str], module: str) -> None:
        for name in links:
            if name in self.links:
                raise UserError(f"{self.where}: module '{module}' brings link '{name}', which "
                                "the assembly already has; rename it in one of the URDFs.")
            self.links[name] = urdf.links[name]
        for name in joints:
            if name in self.joints:
                raise UserError(f"{self.where}: module '{module}' brings joint '{name}', which "
                                "the assembly already has; rename it in one of the URDFs.")
            self.joints[name] = urdf.joints[name]


def _arm(spec: AssemblySpec, where: str, b: _Builder) -> tuple[PlacedModule, str, UrdfRobot]:
    path, module = load_module(spec.arm, "arm", f"{where}: key 'assembly.arm'")
    urdf = _module_urdf(path, module.urdf)
    if module.flange not in urdf.links:
        raise UserError(f"{path}: key 'flange': '{module.flange}' is not a link of "
                        f"{urdf.path.name}. {did_you_mean(module.flange, list(urdf.links))}")
    dropped_links, dropped_joints = _subtree(urdf, module.flange)
    dropped_links = set(dropped_links[1:])
    links = [n for n in urdf.links if n not in dropped_links]
    joints = [n for n in urdf.joints if n not in dropped_joints]
    chain = {j.name for j in urdf.joint_path(module.flange)}
    off_chain = [n for n in joints if urdf.joints[n].type in MOVABLE_TYPES and n not in chain]
    if off_chain:
        raise UserError(f"{path}: not a serial chain up to the flange '{module.flange}': joints "
                        f"{off_chain} move but are not on the path from '{urdf.root}' to it.")
    b.add(urdf, links, joints, spec.arm)
    moving = tuple(j.name for j in urdf.joint_path(module.flange) if j.type in MOVABLE_TYPES)
    if not moving:
        raise UserError(f"{path}: no revolute or prismatic joint between '{urdf.root}' and the "
                        f"flange '{module.flange}'.")
    placed = PlacedModule("arm", spec.arm, "arm", path, moving, links=tuple(links))
    return placed, module.flange, urdf


def _insert_link(i: int, name: str, at: str, direction, arm_joints: tuple[str, ...],
                 where: str, b: _Builder) -> PlacedModule:
    slot = f"links[{i}]"
    path, module = load_module(name, "links", f"{where}: key 'assembly.{slot}.module'")
    assert isinstance(module, LinkModule)
    if at not in arm_joints:
        raise UserError(f"{where}: key 'assembly.{slot}.at': '{at}' is not a joint of the arm. "
                        f"{did_you_mean(at, list(arm_joints))}")
    joint = b.joints[at]
    R = pin.rpy.rpyToMatrix(*joint.rpy)
    if direction is not None:
        d = np.asarray(direction, dtype=float)
        if np.linalg.norm(d) < 1e-9:
            raise UserError(f"{where}: key 'assembly.{slot}.direction' is the zero vector.")
    elif np.linalg.norm(joint.xyz) > 1e-9:
        d = R.T @ joint.xyz  # the way the parent link already runs, in the new link's frame
    else:
        d = joint.axis  # no offset to extend: along the joint's axis
    d = d / np.linalg.norm(d)
    link_name = f"extension_before_{at}"  # by place, not module: a swap keeps the bodies' names
    L, m, r = module.length, module.mass, module.radius
    # The tube's frame: z along d (Pinocchio's cylinder inertia is about z).
    R_tube = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d).matrix()
    if module.inertia is not None:
        inertia = np.array(module.inertia)
    else:
        I = R_tube @ pin.Inertia.FromCylinder(m, r, L).inertia @ R_tube.T
        inertia = np.array([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
    shape = Geometry("cylinder", L / 2 * d, pin.rpy.matrixToRpy(R_tube), np.array([r, L]))
    b.add(UrdfRobot(link_name, path, {link_name: Link(
        link_name, Inertial(m, L / 2 * d, np.zeros(3), inertia), (shape,), (shape,))}, {},
        link_name, {link_name: ()}), [link_name], [], name)
    mount = Joint(f"{link_name}_mount", "fixed", joint.parent, link_name, joint.xyz, joint.rpy,
                  np.array([1.0, 0.0, 0.0]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    b.joints[mount.name] = mount
    b.joints[at] = replace(joint, parent=link_name, xyz=L * d, rpy=np.zeros(3))
    return PlacedModule(slot, name, "link", path, (), at=at, links=(link_name,))


def _tool(spec: AssemblySpec, flange: str, where: str, b: _Builder) -> PlacedModule:
    path, module = load_module(spec.tool, "tool", f"{where}: key 'assembly.tool'")
    assert isinstance(module, ToolModule)
    urdf = _module_urdf(path, module.urdf)
    if module.root_link not in urdf.links:
        raise UserError(f"{path}: key 'root_link': '{module.root_link}' is not a link of "
                        f"{urdf.path.name}. {did_you_mean(module.root_link, list(urdf.links))}")
    links, joints = _subtree(urdf, module.root_link)
    moving = [j for j in joints if urdf.joints[j].type in MOVABLE_TYPES]
    for finger in module.finger_joints:
        if finger not in moving:
            raise UserError(f"{path}: key 'finger_joints': '{finger}' is not a moving joint below "
                            f"'{module.root_link}'; the tool's moving joints are "
                            f"{moving or 'none'}.")
    others = [j for j in moving if j not in module.finger_joints]
    if others:
        raise UserError(f"{path}: joints {others} move below '{module.root_link}' but are not "
                        "finger joints; a tool's only moving joints are its fingers.")
    b.add(urdf, links, joints, spec.tool)
    mount: Placement = spec.tool_mount or module.mount
    joint = Joint(f"{module.root_link}_mount", "fixed", flange, module.root_link,
                  np.array(mount.xyz, dtype=float), np.array(mount.rpy, dtype=float),
                  np.array([1.0, 0.0, 0.0]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if joint.name in b.joints:
        raise UserError(f"{where}: the tool's mount joint '{joint.name}' clashes with a joint "
                        "of the arm.")
    b.joints[joint.name] = joint
    return PlacedModule("tool", spec.tool, "tool", path, tuple(module.finger_joints),
                        links=tuple(links))


def build_assembly(spec: AssemblySpec, name: str, source: str | None) -> Assembly:
    """Compose `spec` into one URDF tree; every error names the robot file (`source`) or the
    module file, and the key."""
    where = f"robot '{name}'"  # build_robot puts the robot file in front
    b = _Builder(where)
    arm, flange, arm_urdf = _arm(spec, where, b)
    placed = [arm]
    for i, insert in enumerate(spec.links):
        placed.append(_insert_link(i, insert.module, insert.at, insert.direction, arm.joints,
                                   where, b))
    if spec.tool is not None:
        placed.append(_tool(spec, flange, where, b))
    children: dict[str, list[str]] = {n: [] for n in b.links}
    for joint in b.joints.values():
        children[joint.parent].append(joint.name)
    path = Path(source) if source else Path(f"{name}.assembly")
    urdf = UrdfRobot(name, path, dict(b.links), dict(b.joints), arm_urdf.root,
                     {k: tuple(v) for k, v in children.items()})
    return Assembly(tuple(placed), urdf, flange)


def changed_dofs(old, new) -> tuple[str, ...]:
    """The DoFs (arm joints root → tip, then 'gripper') that a change of assembly from robot
    `old` to robot `new` (both `Robot`s) reaches: every joint in or after the first changed
    module. A robot that is no assembly cannot be compared module by module: all of them."""
    dofs = tuple(new.arm_joints) + (("gripper",) if new.has_gripper else ())
    a, b = old.spec.assembly, new.spec.assembly
    if a is None or b is None or old.assembly.module("arm").source != \
            new.assembly.module("arm").source:
        return dofs
    def links(robot):  # the link module before each joint, by its file
        return {m.at: m.source for m in robot.assembly.modules if m.kind == "link"}

    def tool(robot):
        placed = [m.source for m in robot.assembly.modules if m.kind == "tool"]
        return placed, robot.spec.assembly.tool_mount

    before, after = links(old), links(new)
    moved = [j for j in dofs if j != "gripper" and before.get(j) != after.get(j)]
    reached = dofs[dofs.index(moved[0]):] if moved else ()
    if tool(old) != tool(new) and "gripper" not in reached:
        reached += ("gripper",)
    return reached


def swap_module(spec: RobotSpec, at: str | None, module: str) -> RobotSpec:
    """`spec` with one module taken out and `module` put in its place: the link module before
    arm joint `at`, or the tool where `at` is None (a reconfiguration of the assembly)."""
    if spec.assembly is None:
        raise UserError(f"robot '{spec.name}' is one URDF, not an assembly of modules: it has no "
                        "module to swap (give it an 'assembly' in its robot file).")
    assembly = spec.assembly
    if at is None:
        new = assembly.model_copy(update={"tool": module})
    else:
        places = [link.at for link in assembly.links]
        if at not in places:
            raise UserError(f"robot '{spec.name}' has no link module before joint '{at}'; its "
                            f"link modules sit before {places or 'no joint'}.")
        links = [link.model_copy(update={"module": module}) if link.at == at else link
                 for link in assembly.links]
        new = assembly.model_copy(update={"links": links})
    out = spec.model_copy(update={"assembly": new})
    out._source = spec._source
    return out


def _origin(parent: ET.Element, xyz, rpy) -> None:
    ET.SubElement(parent, "origin", xyz=" ".join(repr(float(v)) for v in xyz),
                  rpy=" ".join(repr(float(v)) for v in rpy))


def _geometry_xml(parent: ET.Element, tag: str, g: Geometry) -> None:
    el = ET.SubElement(parent, tag)
    _origin(el, g.xyz, g.rpy)
    geom = ET.SubElement(el, "geometry")
    if g.kind == "box":
        ET.SubElement(geom, "box", size=" ".join(repr(float(v)) for v in g.size))
    elif g.kind == "sphere":
        ET.SubElement(geom, "sphere", radius=repr(float(g.size[0])))
    elif g.kind == "cylinder":
        ET.SubElement(geom, "cylinder", radius=repr(float(g.size[0])), length=repr(float(g.size[1])))
    else:
        ET.SubElement(geom, "mesh", filename=f"file://{g.mesh_path}",
                      scale=" ".join(repr(float(v)) for v in g.mesh_scale))


def to_urdf_xml(urdf: UrdfRobot) -> str:
    """`urdf` written back as URDF XML (absolute mesh paths), for Pinocchio and for export."""
    robot = ET.Element("robot", name=urdf.name)
    for link in urdf.links.values():
        el = ET.SubElement(robot, "link", name=link.name)
        if link.inertial is not None:
            inertial = ET.SubElement(el, "inertial")
            _origin(inertial, link.inertial.com, link.inertial.rpy)
            ET.SubElement(inertial, "mass", value=repr(float(link.inertial.mass)))
            ET.SubElement(inertial, "inertia", **{k: repr(float(v)) for k, v in zip(
                ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"), link.inertial.inertia)})
        for g in link.visuals:
            _geometry_xml(el, "visual", g)
        for g in link.collisions:
            _geometry_xml(el, "collision", g)
    for joint in urdf.joints.values():
        el = ET.SubElement(robot, "joint", name=joint.name, type=joint.type)
        _origin(el, joint.xyz, joint.rpy)
        ET.SubElement(el, "parent", link=joint.parent)
        ET.SubElement(el, "child", link=joint.child)
        if joint.type != "fixed":
            ET.SubElement(el, "axis", xyz=" ".join(repr(float(v)) for v in joint.axis))
            ET.SubElement(el, "limit", lower=repr(joint.lower), upper=repr(joint.upper),
                          velocity=repr(joint.velocity), effort=repr(joint.effort))
            ET.SubElement(el, "dynamics", damping=repr(joint.damping),
                          friction=repr(joint.friction))
        if joint.mimic is not None:
            ET.SubElement(el, "mimic", joint=joint.mimic)
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")
