"""Faults stage: a module swap, a reconfiguration of an assembled robot applied to the live
simulation.

The link module before an arm joint is taken out and another link module put in its place
(`modbot.robot.assembly.swap_module`). The swapped assembly is built as a robot of its own,
and every robot body's placement and mass properties (and every robot geom's shape) are copied
into the running MuJoCo model by name, so that the plant is exactly the swapped assembly (tested
against a world built from it). The controller's Pinocchio model keeps the old assembly unless
`controller_knows`, as for an undetected swap.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import mujoco
from pydantic import Field

from modbot.errors import UserError
from modbot.faults.base import Fault, FaultParams

BODY_FIELDS = ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia")
GEOM_FIELDS = ("geom_size", "geom_pos", "geom_quat", "geom_rbound", "geom_aabb")


@lru_cache(maxsize=16)
def _swapped_world(robot_spec_json: str, at: str, module: str, scene_json: str, dt: float):
    """(robot, MuJoCo model) of the swapped assembly; cached, a swap per episode builds once."""
    from modbot.robot.assembly import swap_module
    from modbot.robot.chain import build_robot
    from modbot.sim.world import build_world
    from modbot.spec.robot import RobotSpec
    from modbot.spec.scene import SceneSpec

    spec = swap_module(RobotSpec.model_validate_json(robot_spec_json), at, module)
    robot = build_robot(spec)
    return robot, build_world(robot, SceneSpec.model_validate_json(scene_json), dt)


class ModuleSwap(Fault):
    name = "module_swap"
    description = ("The link module before arm joint `at` is taken out and link module `module` "
                   "put in (an assembled robot's reconfiguration): the simulated robot becomes "
                   "the swapped assembly. The controller's model keeps the old one unless "
                   "controller_knows.")

    class Params(FaultParams):
        at: str = Field(min_length=1)  # the arm joint the swapped link module sits before
        module: str = Field(min_length=1)  # a link module name (scenarios/modules/) or path
        controller_knows: bool = False

    @classmethod
    def affected_dofs(cls, params: dict[str, Any], dof_order: tuple[str, ...] | None = None):
        """The joints from `at` to the tip and the gripper: everything the swap moves. Without
        the robot's DoF order, the whole robot."""
        at = params.get("at")
        if dof_order is None or at not in dof_order:
            return None
        return set(dof_order[dof_order.index(at):])

    @classmethod
    def check_robot(cls, params: "ModuleSwap.Params", robot, where: str) -> None:
        """At load time: the robot is an assembly with a link module before `at`, and `module`
        is a link module (`where` names the scenario file and key)."""
        from modbot.spec.modules import load_module

        if robot.assembly is None:
            raise UserError(f"{where}: robot '{robot.name}' is one URDF, not an assembly of "
                            "modules, so it has no module to swap (use 'swapped_module' to "
                            "scale a link, or an assembled robot, docs/modules.md).")
        places = [m.at for m in robot.assembly.modules if m.kind == "link"]
        if params.at not in places:
            raise UserError(f"{where}.at: robot '{robot.name}' has no link module before "
                            f"'{params.at}'; its link modules sit before "
                            f"{', '.join(places) or 'no joint'}.")
        load_module(params.module, "links", f"{where}.module")

    def start(self):
        env, p = self.env, self.params
        robot = env.robot  # checked by check_robot when the scenario was loaded
        new_robot, new_model = _swapped_world(
            robot.spec.model_dump_json(), p.at, p.module,
            env.spec_config.scene.model_dump_json(), float(env.model.opt.timestep))
        m = env.model
        bodies = [m.body(name).id for name in _robot_body_names(m, robot)]
        new_bodies = [new_model.body(m.body(b).name).id for b in bodies]
        body_set = set(bodies)
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in body_set]
        new_geoms = [new_model.geom(m.geom(g).name).id for g in geoms]
        self.saved = {f: getattr(m, f)[bodies].copy() for f in BODY_FIELDS}
        self.saved_geoms = {f: getattr(m, f)[geoms].copy() for f in GEOM_FIELDS}
        self.bodies, self.geoms = bodies, geoms
        for f in BODY_FIELDS:
            getattr(m, f)[bodies] = getattr(new_model, f)[new_bodies]
        for f in GEOM_FIELDS:
            getattr(m, f)[geoms] = getattr(new_model, f)[new_geoms]
        mujoco.mj_setConst(m, mujoco.MjData(m))  # scratch data: keep the state
        if p.controller_knows:
            from modbot.robot.dynamics import build_pinocchio

            model = build_pinocchio(new_robot).model
            model.armature = env.controller.nominal_pin_model.armature.copy()
            env.controller.use_model(model)

    def stop(self):
        m = self.env.model
        for f, values in self.saved.items():
            getattr(m, f)[self.bodies] = values
        for f, values in self.saved_geoms.items():
            getattr(m, f)[self.geoms] = values
        mujoco.mj_setConst(m, mujoco.MjData(m))
        if self.params.controller_knows:
            self.env.controller.use_model(None)


def _robot_body_names(m: mujoco.MjModel, robot) -> list[str]:
    from modbot.sim.world import body_name

    names = [body_name(link) for link in robot.urdf.links] + ["payload"]
    return [n for n in names if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) >= 0]
