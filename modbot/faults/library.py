"""Faults stage: the registry of fault types (`FAULTS`), each a hook with validated parameters.

Motor faults act on the torques the controller asks for, at every physics substep; encoder
faults on what the policy observes (the controller keeps its true state, as a real drive's
current loop would); structural faults change the simulated robot (and, for a swapped module
with `controller_knows: true`, the controller's Pinocchio model too).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Literal

import mujoco
import numpy as np
import pinocchio as pin
from pydantic import Field

from modbot.errors import UserError, did_you_mean
from modbot.faults.base import Fault, FaultParams, JointParams
from modbot.sim.world import body_name


# ----------------------------------------------------------------------------- motors
class LockedJoint(Fault):
    name = "locked_joint"
    description = "The joint locks at its angle at onset (or a given angle), held by the simulation."

    class Params(JointParams):
        angle: float | None = None  # [rad]; None: the angle at onset

    def start(self):
        env, p = self.env, self.params
        j = self.joint_index(p.joint)
        self.eq = env.model.equality(f"lock_{p.joint}").id
        angle = env.data.qpos[env.index.arm_qpos[j]] if p.angle is None else p.angle
        self.saved = env.model.eq_data[self.eq].copy()  # restored exactly at stop
        env.model.eq_data[self.eq][:5] = [angle, 0.0, 0.0, 0.0, 0.0]
        env.data.eq_active[self.eq] = 1

    def stop(self):
        self.env.data.eq_active[self.eq] = 0
        self.env.model.eq_data[self.eq] = self.saved


class FreeJoint(Fault):
    name = "free_joint"
    description = "The joint's motor gives no torque: the joint swings freely."
    Params = JointParams
    uses_motor = True

    def start(self):
        self.j = self.joint_index(self.params.joint)

    def motor(self, motors):
        motors.compose(self.j, scale=0.0)


class WeakMotor(Fault):
    name = "weak_motor"
    description = "The joint's torque is scaled by k (k = 0: no torque, k = 1: nominal)."
    uses_motor = True

    class Params(JointParams):
        scale: float = Field(0.5, ge=0.0, le=1.0)  # k

    def start(self):
        self.j = self.joint_index(self.params.joint)

    def motor(self, motors):
        motors.compose(self.j, scale=self.params.scale)


class TorqueLimit(Fault):
    name = "torque_limit"
    description = "The joint's torque limit drops to `limit` N·m."
    uses_motor = True

    class Params(JointParams):
        limit: float = Field(ge=0.0)  # [N·m]

    def start(self):
        self.j = self.joint_index(self.params.joint)

    def motor(self, motors):
        motors.compose(self.j, limit=self.params.limit)


class IntermittentMotor(Fault):
    name = "intermittent_motor"
    description = ("The joint's motor cuts out: on for `duty` of every `period_steps` control "
                   "steps (mode duty), or off with `probability` at each step (mode random).")
    uses_motor = uses_action = True

    class Params(JointParams):
        mode: Literal["duty", "random"] = "duty"
        duty: float = Field(0.5, ge=0.0, le=1.0)
        period_steps: int = Field(20, ge=1)
        probability: float = Field(0.5, ge=0.0, le=1.0)

    def start(self):
        self.j = self.joint_index(self.params.joint)
        self.on = True

    def action(self, action, step):  # decide the motor state for this control step
        p = self.params
        if p.mode == "duty":
            self.on = (step % p.period_steps) < p.duty * p.period_steps
        else:
            self.on = self.rng.random() >= p.probability
        return action

    def motor(self, motors):
        if not self.on:
            motors.compose(self.j, scale=0.0)


# ----------------------------------------------------------------------------- encoders
class _EncoderFault(Fault):
    uses_observation = True

    def start(self):
        j = self.joint_index(self.params.joint)
        s = {x.name: x for x in self.env.observation_slices}
        self.i_sin, self.i_cos = s["joint_sin"].start + j, s["joint_cos"].start + j
        self.i_vel = s["joint_vel"].start + j

    def read(self, obs):
        return float(np.arctan2(obs[self.i_sin], obs[self.i_cos])), float(obs[self.i_vel])

    def write(self, obs, angle, velocity):
        obs = obs.copy()
        obs[self.i_sin], obs[self.i_cos], obs[self.i_vel] = np.sin(angle), np.cos(angle), velocity
        return obs


class EncoderNoise(_EncoderFault):
    name = "encoder_noise"
    description = "Gaussian noise on the joint's observed angle and velocity."

    class Params(JointParams):
        angle_std: float = Field(0.02, ge=0.0, le=math.pi)  # [rad]
        velocity_std: float = Field(0.1, ge=0.0, le=100.0)  # [rad/s]

    def observation(self, obs, step):
        q, qd = self.read(obs)
        return self.write(obs, q + self.rng.normal(0, self.params.angle_std),
                          qd + self.rng.normal(0, self.params.velocity_std))


class EncoderBias(_EncoderFault):
    name = "encoder_bias"
    description = "A constant offset on the joint's observed angle."

    class Params(JointParams):
        bias: float = Field(0.05, ge=-2 * math.pi, le=2 * math.pi)  # [rad]

    def observation(self, obs, step):
        q, qd = self.read(obs)
        return self.write(obs, q + self.params.bias, qd)


class EncoderStuck(_EncoderFault):
    name = "encoder_stuck"
    description = "The joint's observed angle and velocity freeze at their values at onset."
    Params = JointParams

    def start(self):
        super().start()
        self.value = None

    def observation(self, obs, step):
        if self.value is None:
            self.value = self.read(obs)
        return self.write(obs, *self.value)


class EncoderDropout(_EncoderFault):
    name = "encoder_dropout"
    description = "With `probability` at each step the joint's reading is lost (reads 0 rad, 0 rad/s)."

    class Params(JointParams):
        probability: float = Field(0.5, ge=0.0, le=1.0)

    def observation(self, obs, step):
        if self.rng.random() < self.params.probability:
            return self.write(obs, 0.0, 0.0)
        return obs


# ----------------------------------------------------------------------------- timing
class ActionDelay(Fault):
    name = "action_delay"
    description = "Actions reach the robot `steps` control steps late (zeros until then)."
    uses_action = True

    class Params(FaultParams):
        steps: int = Field(1, ge=1, le=10_000)  # control steps (a delay buffer of that many)

    def start(self):
        n = self.env.action_space.shape[0]
        self.queue = deque([np.zeros(n)] * self.params.steps)

    def action(self, action, step):
        self.queue.append(np.array(action, dtype=float))
        return self.queue.popleft()


class ObservationDelay(Fault):
    name = "observation_delay"
    description = "The policy sees the observation of `steps` control steps ago."
    uses_observation = True

    class Params(FaultParams):
        steps: int = Field(1, ge=1, le=10_000)  # control steps (a delay buffer of that many)

    def start(self):
        self.queue: deque | None = None

    def observation(self, obs, step):
        if self.queue is None:  # the first delayed observations repeat the one at onset
            self.queue = deque([obs.copy()] * self.params.steps)
        self.queue.append(obs.copy())
        return self.queue.popleft()


class AgentDropout(Fault):
    name = "agent_dropout"
    description = ("One agent stops: its DoFs (`dofs`, action names) get zeros, or keep its last "
                   "command (mode repeat).")
    uses_action = True

    class Params(FaultParams):
        dofs: list[str] = Field(min_length=1)  # e.g. [panda_joint5, panda_joint6, panda_joint7, gripper]
        mode: Literal["zeros", "repeat"] = "zeros"

    @classmethod
    def affected_dofs(cls, params, dof_order=None):
        return set(params.get("dofs", []))

    def start(self):
        names = [s.name for s in self.env.action_slices]
        for d in self.params.dofs:
            if d not in names:
                raise UserError(f"fault 'agent_dropout': unknown DoF '{d}'. {did_you_mean(d, names)}")
        self.idx = np.array([names.index(d) for d in self.params.dofs])
        self.last = self.env.last_action[self.idx].copy()  # the agent's last command

    def action(self, action, step):
        action = np.array(action, dtype=float)
        if self.params.mode == "zeros":
            action[self.idx] = 0.0
        else:
            action[self.idx] = self.last
        return action


# ----------------------------------------------------------------------------- structure
class GripperFailure(Fault):
    name = "gripper_failure"
    description = "The gripper sticks open or closed, or its finger force drops to `scale`."
    uses_action = True

    class Params(FaultParams):
        mode: Literal["stuck_open", "stuck_closed", "weak"] = "stuck_open"
        scale: float = Field(0.2, ge=0.0, le=1.0)  # weak: fraction of the force limit

    @classmethod
    def affected_dofs(cls, params, dof_order=None):
        return {"gripper"}

    def start(self):
        env = self.env
        if not env.robot.has_gripper:
            raise UserError("fault 'gripper_failure': this robot has no gripper.")
        self.g = env.n_arm
        if self.params.mode == "weak":
            ids = env.index.gripper_actuator
            self.saved = env.model.actuator_forcerange[ids].copy()
            env.model.actuator_forcerange[ids] = self.saved * self.params.scale

    def stop(self):
        if self.params.mode == "weak":
            self.env.model.actuator_forcerange[self.env.index.gripper_actuator] = self.saved

    def action(self, action, step):
        if self.params.mode == "weak":
            return action
        action = np.array(action, dtype=float)
        action[self.g] = -1.0 if self.params.mode == "stuck_open" else 1.0
        return action


class SwappedModule(Fault):
    name = "swapped_module"
    description = ("The module driven by `joint` is replaced: its link's mass and inertia scaled, "
                   "the offset to the next joint scaled, the joint's damping and motor gear "
                   "scaled. The controller's Pinocchio model keeps the old module unless "
                   "controller_knows.")
    uses_motor = True

    class Params(JointParams):
        # Bounded to modules a simulation can take (100× or 1/100 of the original).
        mass_scale: float = Field(1.0, ge=0.01, le=100.0)
        length_scale: float = Field(1.0, ge=0.01, le=100.0)  # offset from this link to the next joint
        damping_scale: float = Field(1.0, ge=0.0, le=100.0)
        gear_scale: float = Field(1.0, ge=0.01, le=100.0)
        controller_knows: bool = False

    def start(self):
        env, p = self.env, self.params
        m, robot = env.model, env.robot
        j = self.joint_index(p.joint)
        self.j = j
        link = robot.joint(p.joint).child
        self.body = m.body(body_name(link)).id
        children = [jt for jt in robot.urdf.children[link]]
        self.child_bodies = [m.body(body_name(robot.urdf.joints[c].child)).id for c in children]
        self.dof = env.index.arm_qvel[j]
        self.saved = (m.body_mass[self.body].copy(), m.body_inertia[self.body].copy(),
                      m.body_pos[self.child_bodies].copy(), m.dof_damping[self.dof].copy(),
                      env.controller.viscous.copy())
        m.body_mass[self.body] *= p.mass_scale
        m.body_inertia[self.body] *= p.mass_scale
        m.body_pos[self.child_bodies] *= p.length_scale
        m.dof_damping[self.dof] *= p.damping_scale
        mujoco.mj_setConst(m, mujoco.MjData(m))  # scratch data: keep the state
        if p.controller_knows:  # the controller gets a copy of its model with the new module
            env.controller.use_model(self._swapped_pinocchio(p.mass_scale, p.length_scale))
            env.controller.viscous[j] *= p.damping_scale

    def _swapped_pinocchio(self, mass_scale: float, length_scale: float) -> pin.Model:
        """A copy of the controller's Pinocchio model with this module swapped (the fault owns
        it; the robot's own model, which the scripted expert also reads, stays as it is)."""
        model = pin.Model(self.env.controller.nominal_pin_model)
        jid = model.getJointId(self.params.joint)
        inertia = model.inertias[jid]
        model.inertias[jid] = pin.Inertia(inertia.mass * mass_scale, inertia.lever,
                                          inertia.inertia * mass_scale)
        for k in range(1, model.njoints):
            if model.parents[k] == jid:
                placement = model.jointPlacements[k]
                model.jointPlacements[k] = pin.SE3(placement.rotation,
                                                   placement.translation * length_scale)
        return model

    def stop(self):
        env, m = self.env, self.env.model
        mass, inertia, pos, damping, viscous = self.saved
        m.body_mass[self.body], m.body_inertia[self.body] = mass, inertia
        m.body_pos[self.child_bodies] = pos
        m.dof_damping[self.dof] = damping
        mujoco.mj_setConst(m, mujoco.MjData(m))  # scratch data: keep the state
        env.controller.viscous[:] = viscous
        if self.params.controller_knows:
            env.controller.use_model(None)

    def motor(self, motors):
        # A different gear: the same command gives gear_scale times the torque; a controller
        # that knows divides it back out.
        if not self.params.controller_knows:
            motors.compose(self.j, scale=self.params.gear_scale)


class Payload(Fault):
    name = "payload"
    description = "A point mass is attached at the grip point (the controller does not know)."

    class Params(FaultParams):
        mass: float = Field(0.5, ge=0.0, le=1000.0)  # [kg]

    def start(self):
        m = self.env.model
        self.body = m.body("payload").id
        self.saved = (m.body_mass[self.body].copy(), m.body_inertia[self.body].copy())
        r = 0.02  # inertia of a 2 cm sphere, so the body is well posed
        m.body_mass[self.body] = self.params.mass
        m.body_inertia[self.body] = [0.4 * self.params.mass * r * r] * 3
        mujoco.mj_setConst(m, mujoco.MjData(m))

    def stop(self):
        m = self.env.model
        m.body_mass[self.body], m.body_inertia[self.body] = self.saved  # exactly as it was
        mujoco.mj_setConst(m, mujoco.MjData(m))


from modbot.faults.module_swap import ModuleSwap  # noqa: E402 - after the Fault classes

FAULTS: dict[str, type[Fault]] = {cls.name: cls for cls in (
    LockedJoint, FreeJoint, WeakMotor, TorqueLimit, IntermittentMotor, EncoderNoise, EncoderBias,
    EncoderStuck, EncoderDropout, ActionDelay, ObservationDelay, AgentDropout, GripperFailure,
    SwappedModule, Payload, ModuleSwap)}
