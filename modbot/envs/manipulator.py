"""Env stage: `EnvSpec` → a gymnasium env in which MuJoCo is the plant and Pinocchio the controller.

`ManipulatorEnv` owns the simulation loop shared by every task: action → joint-velocity
reference (ramped over the substeps) → torque controller at every substep → MuJoCo step →
observation. Tasks (grasp_lift.py, reach.py) add the reward terms and the success rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from modbot.control.step import ControlStep
from modbot.control.torque import TorqueController
from modbot.envs.layout import action_layout, observation_layout
from modbot.robot.chain import Robot, build_robot
from modbot.robot.dynamics import PinocchioRobot, build_pinocchio
from modbot.sim.indices import WorldIndex, as_slice
from modbot.sim.world import build_world
from modbot.spec.env import EnvSpec

@dataclass
class Assembly:
    """Everything built from an `EnvSpec` once: robot, MuJoCo model, Pinocchio model, indices."""

    spec: EnvSpec
    robot: Robot
    model: mujoco.MjModel
    pin_robot: PinocchioRobot
    index: WorldIndex

    @staticmethod
    def build(spec: EnvSpec) -> "Assembly":
        robot = build_robot(spec.robot)
        model = build_world(robot, spec.scene, spec.timing.physics_dt)
        return Assembly(spec, robot, model, build_pinocchio(robot), WorldIndex.build(model, robot))


def xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions, last axis, as (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


class ManipulatorEnv(gym.Env):
    """Joint-velocity control of a serial-chain arm on a table with a cube (see docs/environment.md).

    Observation and action layouts are `self.observation_slices` and `self.action_slices`.
    Episodes are truncated after `timing.episode_steps` and never terminated by time. A diverging
    simulation ends the episode with `info["diverged"] = True`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    object_name = "cube"
    reward_term_names: tuple[str, ...] = ()

    def __init__(self, spec: EnvSpec | None = None, render_mode: str | None = None,
                 assembly: Assembly | None = None):
        spec = spec if spec is not None else (assembly.spec if assembly else EnvSpec())
        self.spec_config = spec
        self.assembly = assembly or Assembly.build(spec)
        self.robot, self.model = self.assembly.robot, self.assembly.model
        self.index = self.assembly.index
        self.data = mujoco.MjData(self.model)
        self.controller = TorqueController(spec.controller, self.robot, self.assembly.pin_robot,
                                           self.index)
        self.controller.bind(self.model, self.data, spec.timing.substeps)
        self.render_mode = render_mode
        self._renderer = None
        n = self.robot.n_arm
        self.n_arm = n
        self.substeps = spec.timing.substeps
        self.episode_steps = spec.timing.episode_steps
        self.velocity_scale = spec.controller.velocity_scale
        # The one owner of the loop between two actions (reference ramp, torque law, motor map,
        # MuJoCo), compiled or Python behind one `step`.
        self.control_step = ControlStep(self.controller, self.model, self.data,
                                        self.index.arm_actuator, self.substeps,
                                        spec.controller.ramp, spec.controller.observer.gain
                                        if spec.controller.observer.enabled else None)
        self.motors = self.control_step.motors  # motor faults compose into it
        self.last_ref = self.control_step.last_ref  # reference at the last substep [rad/s]
        self.observation_slices = observation_layout(self.robot, self.object_name,
                                                     tuple(spec.observation.extras))
        self.action_slices = action_layout(self.robot)
        obs_dim = self.observation_slices[-1].stop
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (len(self.action_slices),), np.float32)
        self._obs = np.zeros(obs_dim)
        self._slices = {s.name: s.as_slice() for s in self.observation_slices}
        self._twist = np.zeros(6)
        self._bind_observation()
        self.last_action = np.zeros(len(self.action_slices))
        if self.robot.has_gripper:
            self.gripper_open, self.gripper_closed = self.robot.gripper_range()
            g = spec.robot.gripper  # the reset's finger targets (the first finger's value, mirrored)
            self.gripper_start = (g.start_position * self.robot.finger_signs()
                                  if g.start_position is not None
                                  else 0.5 * (self.gripper_open + self.gripper_closed))
        self._pairs: set[tuple[int, int]] | None = None
        self._step_count = 0
        self.nominal_cube_pos = self._nominal_cube_position()
        self.cube_start = self.nominal_cube_pos.copy()

    # ----------------------------------------------------------------------------- geometry
    def _nominal_cube_position(self) -> np.ndarray:
        """Cube centre on the table, offset horizontally from the grip point at q0 [m]."""
        scene = self.spec_config.scene
        self.data.qpos[self.index.arm_qpos] = self.robot.q0
        mujoco.mj_kinematics(self.model, self.data)
        grip = self.data.site_xpos[self.index.grip_site]
        return np.array([grip[0] + scene.cube_offset_xy[0], grip[1] + scene.cube_offset_xy[1],
                         scene.table_height + scene.cube_half_size])

    @property
    def grip_point(self) -> np.ndarray:
        """Grip point in the world frame [m]."""
        return self.data.site_xpos[self.index.grip_site]

    @property
    def cube_position(self) -> np.ndarray:
        return self.data.qpos[self.index.cube_qpos][:3]

    @property
    def control_dt(self) -> float:
        return self.spec_config.control_dt

    def contact_pairs(self) -> set[tuple[int, int]]:
        """Geom pairs (low id, high id) in contact now; computed once per step."""
        if self._pairs is None:
            geoms = self.data.contact.geom[: self.data.ncon].tolist()
            self._pairs = {(a, b) if a < b else (b, a) for a, b in geoms}
        return self._pairs

    def contact_between(self, geom_a: int, geom_b: int) -> bool:
        pair = (geom_a, geom_b) if geom_a < geom_b else (geom_b, geom_a)
        return pair in self.contact_pairs()

    def is_grasped(self) -> bool:
        """Both fingertip pads touch the cube."""
        pads = self.index.pads
        return len(pads) >= 2 and all(self.contact_between(p, self.index.cube_geom) for p in pads)

    # ----------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d, idx, noise = self.model, self.data, self.index, self.spec_config.start_noise
        mujoco.mj_resetData(m, d)
        rng = self.np_random
        q = self.robot.q0 + rng.uniform(-noise.joints, noise.joints, self.n_arm)
        d.qpos[idx.arm_qpos] = np.clip(q, self.robot.arm_lower, self.robot.arm_upper)
        if self.robot.has_gripper:
            d.qpos[idx.gripper_qpos] = self.gripper_start
            d.ctrl[idx.gripper_actuator] = self.gripper_start
        cube = self.nominal_cube_pos.copy()
        cube[:2] += rng.uniform(-noise.cube_xy, noise.cube_xy, 2)
        yaw = rng.uniform(-noise.cube_yaw, noise.cube_yaw)
        d.qpos[idx.cube_qpos] = np.concatenate([cube, [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]])
        self.cube_start = cube
        self.control_step.reset()
        self.last_action = np.zeros(self.action_space.shape)
        self._step_count = 0
        self._reset_task(rng)
        mujoco.mj_forward(m, d)
        self._observe()
        return self._obs.copy(), self._reset_info()

    def step(self, action):
        reward, terminated, truncated, info = self.step_in_place(action)
        return self._obs.copy(), reward, terminated, truncated, info

    def step_in_place(self, action) -> tuple[float, bool, bool, dict[str, Any]]:
        """`step` without the copy of the observation, which stays in `self.observation_buffer`
        (overwritten by the next step): for wrappers that gather from it (modbot.agents)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {self.action_space.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or inf: {a}")
        a = np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip costs 3 µs on 8 numbers
        self.last_action = a  # the action the robot received (after any fault hooks)
        d = self.data
        self._set_gripper(a)
        np.multiply(a[:self.n_arm], self.velocity_scale, out=self.control_step.cmd)
        warned = self.control_step.step()
        diverged = warned or not np.isfinite(d.qpos @ d.qpos + d.qvel @ d.qvel)
        self._step_count += 1
        truncated = self._step_count >= self.episode_steps
        if diverged:
            # MuJoCo reset its state or produced NaN: end the episode, keep the last good obs.
            info = self._reset_info() | {"diverged": True, "reward_terms": dict.fromkeys(
                self.reward_term_names, 0.0)}
            return 0.0, False, True, info
        self._observe()
        reward, info = self._task_reward(a)
        info["diverged"] = False
        residual = self.control_step.residual
        if residual is not None:  # the momentum observer's per-joint residual [N·m]
            info["residual"] = residual.copy()
        return reward, False, truncated, info

    @property
    def observation_buffer(self) -> np.ndarray:
        """The env's own observation array, which `step` and `reset` copy and fill in place."""
        return self._obs

    def reserve_observation_tail(self, size: int) -> np.ndarray:
        """Move the observation to the head of a buffer `size` values longer and return that
        buffer: a wrapper writes its own values (the agents' previous actions) into the tail and
        gathers every agent's view from the one array, without copying the observation."""
        n = len(self._obs)
        buffer = np.zeros(n + size)
        buffer[:n] = self._obs
        self._obs = buffer[:n]
        self._bind_observation()  # the views point at the new array
        return buffer

    def _set_gripper(self, a: np.ndarray) -> None:
        if self.robot.has_gripper:
            g = 0.5 * (a[self.n_arm] + 1.0)  # 0 = open, 1 = closed
            self.data.ctrl[self.index.gripper_actuator] = self.gripper_open + g * (
                self.gripper_closed - self.gripper_open)

    @property
    def last_commanded_torque(self) -> np.ndarray:
        """The controller's arm torques at the last substep, before the motor map [N·m]."""
        return self.control_step.last_commanded_torque

    @property
    def applied_torque(self) -> np.ndarray:
        """Arm motor torques MuJoCo applied at the last substep, after its clamps [N·m]."""
        return self.data.actuator_force[self.index.arm_actuator]

    def _bind_observation(self) -> None:
        """Views of MjData and of the observation buffer, so `_observe` neither looks up nor
        copies anything but the values it needs (it runs at every control step)."""
        d, idx, o = self.data, self.index, self._obs
        view = {name: o[sl] for name, sl in self._slices.items()}
        self._arm_q = d.qpos[as_slice(idx.arm_qpos)]
        self._arm_qd = d.qvel[as_slice(idx.arm_qvel)]
        self._fingers = d.qpos[as_slice(idx.gripper_qpos)] if "finger_pos" in view else None
        self._hand_pos, self._hand_quat = d.xpos[idx.tip_body], d.xquat[idx.tip_body]
        self._grip_site = d.site_xpos[idx.grip_site]
        name = self.object_name
        self._view = view
        self._copies = [(view["joint_vel"], self._arm_qd), (view["hand_pos"], self._hand_pos),
                        (view["hand_linvel"], self._twist[3:]),
                        (view["hand_angvel"], self._twist[:3])]
        if self._fingers is not None:
            self._copies.append((view["finger_pos"], self._fingers))
        self._obj_pos, self._obj_quat = view[f"{name}_pos"], view[f"{name}_quat"]
        self._residual_view = view.get("residual")
        self._grip_minus = view[f"grip_minus_{name}"]

    def _observe(self) -> np.ndarray:
        self._pairs = None  # new physics state: contacts change
        v, o = self._view, self._obs
        np.sin(self._arm_q, out=v["joint_sin"])
        np.cos(self._arm_q, out=v["joint_cos"])
        # mj_objectVelocity gives (angular, linear) at the body frame origin (XBODY; BODY would
        # be the centre of mass), world-aligned.
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_XBODY,
                                 self.index.tip_body, self._twist, 0)
        for dst, src in self._copies:
            dst[:] = src
        quat = v["hand_quat"]  # MuJoCo's (w, x, y, z) → (x, y, z, w)
        quat[:3], quat[3] = self._hand_quat[1:], self._hand_quat[0]
        obj_pos, obj_quat = self._object_pose()
        self._obj_pos[:], self._obj_quat[:] = obj_pos, obj_quat
        np.subtract(self._grip_site, obj_pos, out=self._grip_minus)
        self._observe_extras(o, self._slices)
        if self._residual_view is not None:
            self._residual_view[:] = self.control_step.residual

    @property
    def hand_twist(self) -> np.ndarray:
        """(linear [m/s], angular [rad/s]) velocity of the hand at the last observation."""
        return np.concatenate([self._twist[3:], self._twist[:3]])

    def render(self):
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        self._renderer.update_scene(self.data, camera="overview")
        return self._renderer.render()

    def episode_figures(self) -> list:
        """The collectors of this task's episode figures (modbot.envs.figures)."""
        from modbot.envs.figures import TaskFigures

        return [TaskFigures(self)]

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ----------------------------------------------------------------------------- task hooks
    def _reset_task(self, rng: np.random.Generator) -> None:
        pass

    def _reset_info(self) -> dict[str, Any]:
        return {}

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        qc = self.data.qpos[self.index.cube_qpos]
        return qc[:3], xyzw(qc[3:])

    def _observe_extras(self, o: np.ndarray, s: dict[str, slice]) -> None:
        pass

    def _task_reward(self, a: np.ndarray) -> tuple[float, dict[str, Any]]:
        raise NotImplementedError
