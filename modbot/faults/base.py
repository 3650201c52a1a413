"""Faults stage: the fault hook interface and its active window.

A fault is active from `onset_step` (a control step of the episode) for `duration_steps`
(None: to the end). While active it may change the policy's action (`action`), the motor torques
at every physics substep (`motor`, through the env's motor map), the observation the policy receives (`observation`), or the
simulated robot itself (`start` / `stop`, e.g. lock a joint, swap a module). An inactive fault
touches nothing, so the trajectory is bit-identical to the fault-free one.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from modbot.control.motors import MotorMap
from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError, did_you_mean
from modbot.spec.base import StrictModel


class FaultParams(StrictModel):
    """Base of each fault's parameters."""


class JointParams(FaultParams):
    joint: str  # an arm joint name


class Fault:
    name: ClassVar[str]
    description: ClassVar[str]
    Params: ClassVar[type[FaultParams]] = FaultParams

    def __init__(self, params: FaultParams, env: ManipulatorEnv, rng: np.random.Generator):
        self.params = params
        self.env = env
        self.rng = rng

    # ---- helpers
    def joint_index(self, joint: str) -> int:
        """Index of an arm joint in modbot's joint order (torques, obs slices, actions)."""
        names = list(self.env.robot.arm_joints)
        if joint not in names:
            raise UserError(f"fault '{self.name}': unknown joint '{joint}'. "
                            f"{did_you_mean(joint, names)}")
        return names.index(joint)

    @classmethod
    def affected_dofs(cls, params: dict[str, Any],
                      dof_order: tuple[str, ...] | None = None) -> set[str] | None:
        """The DoFs (action names) this fault acts on, from its (unvalidated) parameters, a
        randomized joint's choices included; None: the whole robot (a delay, a payload).
        `dof_order`: the robot's DoF names root → tip, then the gripper, for a fault whose
        reach depends on where it sits (a module swap). Adaptation retrains the agents whose
        cluster holds one of them."""
        joints = params.get("joint")
        if joints is None:
            return None
        return set(joints) if isinstance(joints, list) else {joints}

    @classmethod
    def check_robot(cls, params: FaultParams, robot, where: str) -> None:
        """At load time, after the parameters validate: raise a UserError (naming `where`) if
        this robot cannot take the fault. Joint names are checked for every fault already; a
        module swap also needs an assembly with a link module at `at`."""

    # ---- hooks (defaults do nothing)
    def start(self) -> None:
        """At onset."""

    def stop(self) -> None:
        """At the end of the window, and at reset if still active (restore the robot)."""

    def motor(self, motors: MotorMap) -> None:
        """At each control step while active (after `action`): compose this fault's per-joint
        (scale, limit) into the env's motor map, which both backends apply to the controller's
        torques at every substep (modbot.control.motors)."""

    def action(self, action: np.ndarray, step: int) -> np.ndarray:
        """The policy's action, before the env, at each control step while active."""
        return action

    def observation(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The observation handed to the policy, at each control step while active."""
        return obs

    uses_motor: ClassVar[bool] = False
    uses_action: ClassVar[bool] = False
    uses_observation: ClassVar[bool] = False


class FaultWindow(StrictModel):
    onset_step: int = Field(0, ge=0)  # control step of the episode at which it starts
    duration_steps: int | None = Field(None, ge=1)  # None: permanent

    def active(self, step: int) -> bool:
        return step >= self.onset_step and (self.duration_steps is None
                                            or step < self.onset_step + self.duration_steps)


def describe(cls: type[Fault]) -> dict[str, Any]:
    """`modbot faults list` entry: name, description, parameters with types and defaults."""
    params = []
    for key, field in cls.Params.model_fields.items():
        params.append({"name": key, "type": str(field.annotation).replace("typing.", ""),
                       "default": None if field.is_required() else field.default,
                       "required": field.is_required(),
                       "description": field.description or ""})
    return {"name": cls.name, "description": cls.description, "parameters": params}
