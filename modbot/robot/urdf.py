"""URDF → `UrdfRobot`: links (inertials, collision and visual geometry) and joints, as plain data.

We parse the URDF ourselves (rather than let MuJoCo's importer do it) so that the MuJoCo world,
the index maps and the Pinocchio model all start from the same, checked description, and so that
mesh formats MuJoCo cannot read can be replaced by the collision meshes.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from modbot.errors import UserError
from modbot.robot.sources import resolve_package_uri

JOINT_TYPES = ("revolute", "prismatic", "fixed", "continuous", "floating", "planar")
MOVABLE_TYPES = ("revolute", "prismatic")
MESH_FORMATS_MUJOCO_READS = (".stl", ".obj", ".msh")


@dataclass(frozen=True)
class Inertial:
    """Mass properties of a link, in the link frame."""

    mass: float  # [kg]
    com: np.ndarray  # centre of mass in the link frame [m], (3,)
    rpy: np.ndarray  # orientation of the inertia frame in the link frame [rad], (3,)
    inertia: np.ndarray  # (ixx, iyy, izz, ixy, ixz, iyz) in the inertia frame [kg·m²]


@dataclass(frozen=True)
class Geometry:
    """One visual or collision shape of a link, placed in the link frame."""

    kind: str  # "box" | "sphere" | "cylinder" | "mesh"
    xyz: np.ndarray  # [m]
    rpy: np.ndarray  # [rad]
    size: np.ndarray  # box: full sizes; sphere: (r,); cylinder: (r, length) [m]
    mesh_path: Path | None = None
    mesh_scale: np.ndarray | None = None


@dataclass(frozen=True)
class Link:
    name: str
    inertial: Inertial | None
    visuals: tuple[Geometry, ...]
    collisions: tuple[Geometry, ...]


@dataclass(frozen=True)
class Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray  # child frame origin in the parent frame [m]
    rpy: np.ndarray  # child frame orientation in the parent frame [rad]
    axis: np.ndarray  # unit axis in the child frame
    lower: float  # [rad] or [m]
    upper: float  # [rad] or [m]
    velocity: float  # [rad/s] or [m/s]
    effort: float  # [N·m] or [N]
    damping: float  # [N·m·s/rad] from <dynamics>, 0 if absent
    friction: float  # [N·m] from <dynamics>, 0 if absent
    mimic: str | None = None


@dataclass(frozen=True)
class UrdfRobot:
    name: str
    path: Path
    links: dict[str, Link]
    joints: dict[str, Joint]  # in document order
    root: str
    children: dict[str, tuple[str, ...]] = field(repr=False)  # link → child joint names

    def joint_path(self, tip_link: str) -> list[Joint]:
        """The joints from the root link to `tip_link`, root first."""
        parent_joint = {j.child: j for j in self.joints.values()}
        path: list[Joint] = []
        link = tip_link
        while link != self.root:
            joint = parent_joint[link]
            path.append(joint)
            link = joint.parent
        return path[::-1]


def _floats(text: str | None, n: int, default: float, where: str) -> np.ndarray:
    if text is None:
        return np.full(n, default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise UserError(f"{where}: expected {n} numbers, got '{text}'.") from None
    if values.size != n:
        raise UserError(f"{where}: expected {n} numbers, got '{text}'.")
    if not np.isfinite(values).all():  # Pinocchio and MuJoCo would fail on them far from here
        raise UserError(f"{where}: expected {n} finite numbers, got '{text}'.")
    return values


def _number(text: str | None, default: float, where: str) -> float:
    return float(_floats(text, 1, default, where)[0])


def _origin(elem: ET.Element | None, where: str) -> tuple[np.ndarray, np.ndarray]:
    if elem is None:
        return np.zeros(3), np.zeros(3)
    return (_floats(elem.get("xyz"), 3, 0.0, f"{where} origin xyz"),
            _floats(elem.get("rpy"), 3, 0.0, f"{where} origin rpy"))


def _geometry(elem: ET.Element, urdf_path: Path, where: str) -> Geometry | None:
    where_file = f"{urdf_path}: {where}"
    xyz, rpy = _origin(elem.find("origin"), where_file)
    geom = elem.find("geometry")
    if geom is None or len(geom) == 0:
        raise UserError(f"{urdf_path}: {where} has no <geometry>.")
    shape = geom[0]
    if shape.tag == "box":
        return Geometry("box", xyz, rpy,
                        _floats(shape.get("size"), 3, 0.0, f"{where_file} box size"))
    if shape.tag == "sphere":
        return Geometry("sphere", xyz, rpy, np.array([_number(shape.get("radius"), 0.0,
                                                              f"{where_file} sphere radius")]))
    if shape.tag == "cylinder":
        size = np.array([_number(shape.get("radius"), 0.0, f"{where_file} cylinder radius"),
                         _number(shape.get("length"), 0.0, f"{where_file} cylinder length")])
        return Geometry("cylinder", xyz, rpy, size)
    if shape.tag == "mesh":
        uri = shape.get("filename")
        if not uri:
            raise UserError(f"{urdf_path}: {where} mesh has no filename.")
        mesh_path = resolve_package_uri(uri, urdf_path)
        scale = _floats(shape.get("scale"), 3, 1.0, f"{where_file} mesh scale")
        return Geometry("mesh", xyz, rpy, np.zeros(0), mesh_path, scale)
    raise UserError(f"{urdf_path}: {where} has unknown geometry <{shape.tag}>; "
                    "valid: box, sphere, cylinder, mesh.")


def _inertial(elem: ET.Element | None, where: str) -> Inertial | None:
    if elem is None:
        return None
    xyz, rpy = _origin(elem.find("origin"), where)
    mass_el, inertia_el = elem.find("mass"), elem.find("inertia")
    mass = _number(mass_el.get("value"), 0.0, f"{where} mass") if mass_el is not None else 0.0
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    inertia = np.array([_number(inertia_el.get(k), 0.0, f"{where} inertia {k}")
                        if inertia_el is not None else 0.0 for k in keys])
    return Inertial(mass, xyz, rpy, inertia)


def load_urdf(path: str | os.PathLike) -> UrdfRobot:
    """Parse a URDF file. Raises `UserError` for a missing or malformed file."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"URDF file not found: {path}")
    try:
        root_el = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"{path}: not a valid XML/URDF file ({exc}).") from None
    if root_el.tag != "robot":
        raise UserError(f"{path}: the root element is <{root_el.tag}>, a URDF needs <robot>.")

    links: dict[str, Link] = {}
    for el in root_el.findall("link"):
        name = el.get("name")
        if not name:
            raise UserError(f"{path}: a <link> has no name.")
        where = f"link '{name}'"
        visuals = tuple(g for v in el.findall("visual")
                        if (g := _geometry(v, path, f"{where} visual")) is not None)
        collisions = tuple(g for c in el.findall("collision")
                           if (g := _geometry(c, path, f"{where} collision")) is not None)
        links[name] = Link(name, _inertial(el.find("inertial"), f"{path}: {where}"), visuals,
                           collisions)

    joints: dict[str, Joint] = {}
    for el in root_el.findall("joint"):
        name, jtype = el.get("name"), el.get("type")
        where = f"joint '{name}'"
        if jtype not in JOINT_TYPES:
            raise UserError(f"{path}: {where} has type '{jtype}'; valid: {', '.join(JOINT_TYPES)}.")
        parent_el, child_el = el.find("parent"), el.find("child")
        if parent_el is None or child_el is None:
            raise UserError(f"{path}: {where} needs a <parent> and a <child>.")
        parent, child = parent_el.get("link"), child_el.get("link")
        for role, link in (("parent", parent), ("child", child)):
            if link not in links:
                raise UserError(f"{path}: {where} names {role} link '{link}', which is not defined.")
        xyz, rpy = _origin(el.find("origin"), f"{path}: {where}")
        axis_el = el.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, 0.0,
                       f"{path}: {where} axis")
        if axis_el is None:
            axis = np.array([1.0, 0.0, 0.0])
        if jtype in MOVABLE_TYPES + ("continuous",) and np.linalg.norm(axis) < 1e-12:
            raise UserError(f"{path}: {where} has a zero axis.")
        axis = axis / max(np.linalg.norm(axis), 1e-12)
        limit = el.find("limit")
        dyn = el.find("dynamics")
        mimic = el.find("mimic")
        def value(el, key: str) -> float:  # an attribute of <limit> or <dynamics>, or 0
            return 0.0 if el is None else _number(el.get(key), 0.0, f"{path}: {where} {el.tag} {key}")

        lower, upper = value(limit, "lower"), value(limit, "upper")
        if jtype in MOVABLE_TYPES and limit is None:
            raise UserError(f"{path}: {where} ({jtype}) has no <limit>; URDF requires one.")
        joints[name] = Joint(
            name=name, type=jtype, parent=parent, child=child, xyz=xyz, rpy=rpy, axis=axis,
            lower=lower, upper=upper,
            velocity=value(limit, "velocity"), effort=value(limit, "effort"),
            damping=value(dyn, "damping"), friction=value(dyn, "friction"),
            mimic=mimic.get("joint") if mimic is not None else None,
        )

    children_of: dict[str, list[str]] = {name: [] for name in links}
    child_links = set()
    for joint in joints.values():
        if joint.child in child_links:
            raise UserError(f"{path}: link '{joint.child}' has two parent joints; "
                            "a URDF must be a tree.")
        child_links.add(joint.child)
        children_of[joint.parent].append(joint.name)
    roots = [name for name in links if name not in child_links]
    if len(roots) != 1:
        raise UserError(f"{path}: a URDF needs exactly one root link, found {roots or 'none'}.")
    return UrdfRobot(root_el.get("name", path.stem), path, links, joints, roots[0],
                     {k: tuple(v) for k, v in children_of.items()})
