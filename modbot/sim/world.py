"""Sim stage: `Robot` + scene spec → a MuJoCo model built with `MjSpec` (robot, table, cube, floor).

Each URDF link becomes a body (fixed joints become bodies without a joint, so kinematics and mass
properties match Pinocchio's exactly), with explicit inertials (`inertiafromgeom` is off: the URDF
is the source of mass properties). Visual meshes MuJoCo cannot read (e.g. COLLADA) fall back to
the link's collision geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from modbot.errors import UserError
from modbot.robot.chain import Robot
from modbot.robot.urdf import MESH_FORMATS_MUJOCO_READS, Geometry
from modbot.spec.scene import SceneSpec

# Collision bits: robot geoms collide with the environment, never with each other (self
# collisions of convex-hull link meshes at the start pose would only add spurious forces).
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
ENV_CONTYPE, ENV_CONAFFINITY = 1, 1
VISUAL_GROUP, COLLISION_GROUP = 2, 3


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) → unit quaternion (w, x, y, z)."""
    r, p, y = 0.5 * np.asarray(rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy,
                     sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy])


@dataclass(frozen=True)
class WorldNames:
    """Names of the scene elements that the rest of modbot looks up."""

    cube_body: str = "cube"
    cube_geom: str = "cube"
    cube_joint: str = "cube_free"
    table_geom: str = "table"
    grip_site: str = "grip_point"
    left_pad: str = "pad_left"
    right_pad: str = "pad_right"


NAMES = WorldNames()


def body_name(link: str) -> str:
    """MuJoCo body name of a URDF link ('world' is MuJoCo's own world body)."""
    return "urdf_world" if link == "world" else link


def _add_geom(body: mujoco.MjsBody, spec: mujoco.MjSpec, geom: Geometry, name: str,
              mesh_names: dict[str, str], visual: bool) -> mujoco.MjsGeom:
    g = body.add_geom(name=name, pos=geom.xyz, quat=rpy_to_quat(geom.rpy))
    if geom.kind == "box":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, 0.5 * geom.size
    elif geom.kind == "sphere":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [geom.size[0], 0, 0]
    elif geom.kind == "cylinder":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [geom.size[0], 0.5 * geom.size[1], 0]
    else:
        key = str(geom.mesh_path) + str(tuple(geom.mesh_scale))
        if key not in mesh_names:
            mesh_names[key] = f"mesh{len(mesh_names)}_{geom.mesh_path.stem}"
            spec.add_mesh(name=mesh_names[key], file=str(geom.mesh_path), scale=geom.mesh_scale)
        g.type, g.meshname = mujoco.mjtGeom.mjGEOM_MESH, mesh_names[key]
    if visual:
        g.contype, g.conaffinity, g.group = 0, 0, VISUAL_GROUP
        g.rgba = [0.85, 0.85, 0.88, 1.0]
    else:
        g.contype, g.conaffinity, g.group = ROBOT_CONTYPE, ROBOT_CONAFFINITY, COLLISION_GROUP
        g.rgba = [0.5, 0.5, 0.55, 0.4]
    return g


def _readable(geom: Geometry) -> bool:
    return geom.kind != "mesh" or (geom.mesh_path is not None
                                   and geom.mesh_path.suffix.lower() in MESH_FORMATS_MUJOCO_READS)


def _check_mesh(geom: Geometry, robot: Robot, link: str) -> None:
    if geom.kind == "mesh" and not geom.mesh_path.is_file():
        raise UserError(f"{robot.urdf.path}: link '{link}' uses mesh {geom.mesh_path}, which does "
                        "not exist (check the package:// path or ROS_PACKAGE_PATH).")


def _finger_pad(urdf, finger_link: str) -> tuple[str, int] | None:
    """The fingertip pad: of the collision shapes of the finger link and of the links fixed to
    it (a fingertip link, as on the Baxter gripper), the one farthest from the finger's joint;
    (link, index of its collision), or None where there are none."""
    best, best_distance = None, -1.0

    def visit(link: str, R: np.ndarray, t: np.ndarray) -> None:
        nonlocal best, best_distance
        for k, g in enumerate(urdf.links[link].collisions):
            distance = float(np.linalg.norm(R @ g.xyz + t))
            if distance > best_distance:
                best, best_distance = (link, k), distance
        for name in urdf.children[link]:
            joint = urdf.joints[name]
            if joint.type == "fixed":
                visit(joint.child, R @ _rpy_to_matrix(joint.rpy), R @ joint.xyz + t)

    visit(finger_link, np.eye(3), np.zeros(3))
    return best


def _build_robot_bodies(spec: mujoco.MjSpec, robot: Robot, scene: SceneSpec) -> None:
    urdf = robot.urdf
    mesh_names: dict[str, str] = {}
    arm_index = {name: i for i, name in enumerate(robot.arm_joints)}

    def add_link(parent: mujoco.MjsBody, link_name: str, pos, quat) -> None:
        body = parent.add_body(name=body_name(link_name), pos=pos, quat=quat)
        link = urdf.links[link_name]
        inertial = link.inertial
        body.explicitinertial = True
        if inertial is not None and inertial.mass > 0:
            body.mass = inertial.mass
            body.ipos = inertial.com
            body.iquat = rpy_to_quat(inertial.rpy)
            if np.allclose(inertial.inertia, 0.0, atol=1e-12):
                # A point mass (as Baxter's 0.1 g endpoint frames): MuJoCo needs a positive
                # inertia, so that of a ball of 1 mm radius; below 1e-10 kg·m² of Pinocchio's.
                body.inertia = [0.4 * inertial.mass * 1e-6] * 3
            else:
                body.fullinertia = inertial.inertia
        else:
            body.mass, body.inertia = 0.0, [0.0, 0.0, 0.0]
        for g in link.collisions:
            _check_mesh(g, robot, link_name)
        for i, g in enumerate(link.collisions):
            _add_geom(body, spec, g, f"{link_name}/collision{i}", mesh_names, visual=False)
        visuals = [g for g in link.visuals if _readable(g)]
        if len(visuals) < len(link.visuals) or not link.visuals:
            visuals = list(link.collisions)  # fall back to the collision shapes, as documented
        for i, g in enumerate(visuals):
            _check_mesh(g, robot, link_name)
            _add_geom(body, spec, g, f"{link_name}/visual{i}", mesh_names, visual=True)
        for joint_name in urdf.children[link_name]:
            joint = urdf.joints[joint_name]
            child_pos, child_quat = joint.xyz, rpy_to_quat(joint.rpy)
            add_link(body, joint.child, child_pos, child_quat)
            child = spec.body(body_name(joint.child))
            if joint.type in ("revolute", "prismatic") and joint_name in robot.joint_names:
                j = child.add_joint(name=joint_name, axis=joint.axis, range=[joint.lower, joint.upper])
                j.type = (mujoco.mjtJoint.mjJNT_HINGE if joint.type == "revolute"
                          else mujoco.mjtJoint.mjJNT_SLIDE)
                j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                if joint_name in arm_index:
                    i = arm_index[joint_name]
                    j.damping = [robot.arm_damping[i], 0.0, 0.0]  # [linear, polynomial terms]
                    j.frictionloss = robot.arm_frictionloss[i]
                    j.armature = robot.spec.armature
                else:
                    j.damping = [joint.damping, 0.0, 0.0]

    base = spec.worldbody.add_body(name="robot_base", pos=robot.spec.base_position)
    add_link(base, urdf.root, [0, 0, 0], [1, 0, 0, 0])

    # Actuators: a torque motor per arm joint (effort limit from the URDF), position actuators
    # for the fingers (the env mirrors one command to all of them).
    for name in robot.arm_joints:
        effort = robot.joint(name).effort
        a = spec.add_actuator(name=f"motor_{name}", target=name)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_motor()
        a.ctrlrange = [-effort, effort]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    g = robot.spec.gripper
    for name in robot.gripper_joints:
        joint = robot.joint(name)
        a = spec.add_actuator(name=f"finger_{name}", target=name)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=g.kp, kv=g.kv)
        a.ctrlrange = [joint.lower, joint.upper]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-g.force_limit, g.force_limit]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    # One disabled joint-equality constraint per arm joint: fault injection enables it to lock
    # the joint in the simulation (q = polycoef[0]), not through the policy or the controller.
    for name in robot.arm_joints:
        eq = spec.add_equality(name=f"lock_{name}", type=mujoco.mjtEq.mjEQ_JOINT, name1=name)
        eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
        eq.active = False
        eq.solref = [0.004, 1.0]  # stiff: two physics steps of time constant

    # Fingertip pads, for grasp detection, and the grip point between them.
    tip = spec.body(body_name(robot.tip_link))
    pad_centres = []
    for side, joint_name in zip((NAMES.left_pad, NAMES.right_pad), robot.gripper_joints[:2]):
        finger_link = robot.joint(joint_name).child
        pad = _finger_pad(urdf, finger_link)
        if pad is None:
            raise UserError(f"{urdf.path}: finger link '{finger_link}' has no collision geometry, "
                            "so grasps cannot be detected.")
        link, k = pad
        spec.geom(f"{link}/collision{k}").name = side
        pad_centres.append(_link_point_in_tip(robot, link, urdf.links[link].collisions[k].xyz))
        spec.geom(side).friction = scene.pad_friction
    if robot.spec.grip_point is not None:
        grip = np.array(robot.spec.grip_point)
    elif pad_centres:
        grip = np.mean(pad_centres, axis=0)
    else:
        grip = np.zeros(3)  # arm without gripper: the tip link origin
    # A massless body at the grip point, welded to the hand: a payload fault gives it mass.
    payload = tip.add_body(name="payload", pos=grip)
    payload.explicitinertial = True
    payload.mass, payload.inertia = 0.0, [0.0, 0.0, 0.0]
    tip.add_site(name=NAMES.grip_site, pos=grip, size=[0.008, 0, 0], rgba=[1, 0.2, 0.2, 0.8],
                 group=VISUAL_GROUP)


def _link_point_in_tip(robot: Robot, link: str, point: np.ndarray) -> np.ndarray:
    """A point given in `link`'s frame, expressed in the tip link's frame (gripper at rest)."""
    chain = robot.urdf.joint_path(link)
    tip_chain = robot.urdf.joint_path(robot.tip_link)
    below_tip = chain[len(tip_chain):]
    p = np.asarray(point, dtype=float)
    for joint in reversed(below_tip):
        R = _rpy_to_matrix(joint.rpy)
        p = R @ p + joint.xyz
    return p


def _rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    w, x, y, z = rpy_to_quat(rpy)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _look_at(eye, target) -> list[float]:
    """MuJoCo camera `xyaxes` for a camera at `eye` looking at `target` (z up)."""
    forward = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return [*x, *y]


def _build_scene(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    world = spec.worldbody
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                           rgba=[0.3, 0.33, 0.36, 1])
    floor.contype, floor.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    half = np.array(scene.table_size) / 2
    top = scene.table_height
    table = world.add_geom(name=NAMES.table_geom, type=mujoco.mjtGeom.mjGEOM_BOX,
                           pos=[scene.table_position[0], scene.table_position[1], top - half[2]],
                           size=half, rgba=[0.55, 0.42, 0.3, 1], friction=[1.0, 0.005, 0.0001])
    table.contype, table.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    # The robot stands on a pedestal beside the table (visual only).
    world.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   pos=[scene.pedestal_xy[0], scene.pedestal_xy[1], scene.pedestal_height / 2],
                   size=[0.1, scene.pedestal_height / 2, 0], rgba=[0.2, 0.2, 0.22, 1],
                   contype=0, conaffinity=0)
    cube = world.add_body(name=NAMES.cube_body, pos=[0, 0, top + scene.cube_half_size])
    cube.add_freejoint(name=NAMES.cube_joint)
    s = 2 * scene.cube_half_size
    cube.explicitinertial = True
    cube.mass = scene.cube_mass
    cube.inertia = [scene.cube_mass * s * s / 6] * 3
    g = cube.add_geom(name=NAMES.cube_geom, type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[scene.cube_half_size] * 3, rgba=[0.85, 0.2, 0.2, 1],
                      friction=scene.cube_friction)
    g.contype, g.conaffinity, g.condim = ENV_CONTYPE, ENV_CONAFFINITY, 4
    cube.add_site(name="cube_centre", size=[0.005, 0, 0], group=VISUAL_GROUP)
    world.add_light(name="top", pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    world.add_light(name="front", pos=[1.5, -2.0, 2.5], dir=[-0.5, 0.7, -0.6],
                    diffuse=[0.5, 0.5, 0.5], castshadow=False)
    world.add_camera(name="overview", pos=[0.9, -1.5, 1.75],
                     xyaxes=_look_at([0.9, -1.5, 1.75], [-0.25, 0.0, 1.0]))


def build_world_spec(robot: Robot, scene: SceneSpec, timestep: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = f"modbot_{robot.name}"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # URDF angles are radians
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # better-behaved friction for grasps
    spec.option.noslip_iterations = scene.noslip_iterations
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 960, 720
    _build_robot_bodies(spec, robot, scene)  # first, so the robot's qpos/qvel come first
    _build_scene(spec, scene)
    return spec


def build_world(robot: Robot, scene: SceneSpec, timestep: float) -> mujoco.MjModel:
    """Compile the world. Mesh or model errors become `UserError`s naming the URDF."""
    spec = build_world_spec(robot, scene, timestep)
    try:
        return spec.compile()
    except ValueError as exc:
        raise UserError(f"{robot.urdf.path}: MuJoCo could not build this robot: {exc}") from None
