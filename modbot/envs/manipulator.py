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

from modbot.control.torque import TorqueController
from modbot.envs.layout import action_layout, observation_layout
from modbot.robot.chain import Robot, build_robot
from modbot.robot.dynamics import PinocchioRobot, build_pinocchio
from modbot.sim.indices import WorldIndex
from modbot.sim.world import build_world
from modbot.spec.env import EnvSpec

_BAD_STATE_WARNINGS = np.array([mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                mujoco.mjtWarning.mjWARN_BADQACC], dtype=int)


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


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return wxyz[[1, 2, 3, 0]]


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
        self.controller.bind(self.data.qpos, self.data.qvel)
        self.render_mode = render_mode
        self._renderer = None
        n = self.robot.n_arm
        self.n_arm = n
        self.substeps = spec.timing.substeps
        self.episode_steps = spec.timing.episode_steps
        self.velocity_scale = spec.controller.velocity_scale
        # Fraction of the way from the last reference to the new one at each substep.
        self._ramp = (np.arange(1, self.substeps + 1) / self.substeps if spec.controller.ramp
                      else np.ones(self.substeps))
        self.observation_slices = observation_layout(self.robot, self.object_name,
                                                     tuple(spec.observation.extras))
        self.action_slices = action_layout(self.robot)
        obs_dim = self.observation_slices[-1].stop
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (len(self.action_slices),), np.float32)
        self._obs = np.zeros(obs_dim)
        self._slices = {s.name: s.as_slice() for s in self.observation_slices}
        self._prev_ref = np.zeros(n)  # last arm velocity reference [rad/s]
        self.last_ref = np.zeros(n)  # reference at the last substep [rad/s]
        self.last_action = np.zeros(len(self.action_slices))
        arm_act = self.index.arm_actuator
        self._arm_actuator = (slice(int(arm_act[0]), int(arm_act[0]) + n)
                              if np.array_equal(arm_act, np.arange(arm_act[0], arm_act[0] + n))
                              else arm_act)
        if self.robot.has_gripper:
            self.gripper_open, self.gripper_closed = self.robot.gripper_range()
        # Motor faults set this to a function of the controller's torques [N·m] → applied ones;
        # while set, the controller's torques before it are kept in last_commanded_torque.
        self.torque_filter = None
        self.last_commanded_torque = np.zeros(n)
        self._twist = np.zeros(6)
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
            g = self.spec_config.robot.gripper
            start = g.start_position if g.start_position is not None else \
                0.5 * (self.gripper_open + self.gripper_closed)
            d.qpos[idx.gripper_qpos] = start
            d.ctrl[idx.gripper_actuator] = start
        cube = self.nominal_cube_pos.copy()
        cube[:2] += rng.uniform(-noise.cube_xy, noise.cube_xy, 2)
        yaw = rng.uniform(-noise.cube_yaw, noise.cube_yaw)
        d.qpos[idx.cube_qpos] = np.concatenate([cube, [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]])
        self.cube_start = cube
        self._prev_ref[:] = 0.0
        self.last_ref = np.zeros(self.n_arm)
        self.last_action = np.zeros(self.action_space.shape)
        self._step_count = 0
        self._reset_task(rng)
        mujoco.mj_forward(m, d)
        return self._observe(), self._reset_info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}")
        a = np.clip(a, -1.0, 1.0)
        self.last_action = a  # the action the robot received (after any fault hooks)
        warnings_before = self._bad_state_warnings()
        self._simulate(a)
        self._step_count += 1
        truncated = self._step_count >= self.episode_steps
        d = self.data
        if self._bad_state_warnings() != warnings_before or not np.isfinite(
                d.qpos @ d.qpos + d.qvel @ d.qvel):
            # MuJoCo reset its state or produced NaN: end the episode, keep the last good obs.
            info = self._reset_info() | {"diverged": True, "reward_terms": dict.fromkeys(
                self.reward_term_names, 0.0)}
            return self._obs.copy(), 0.0, False, True, info
        obs = self._observe()
        reward, info = self._task_reward(a)
        info["diverged"] = False
        return obs, reward, False, truncated, info

    def _simulate(self, a: np.ndarray) -> None:
        m, d, idx = self.model, self.data, self.index
        n = self.n_arm
        cmd = a[:n] * self.velocity_scale
        if self.robot.has_gripper:
            g = 0.5 * (a[n] + 1.0)  # 0 = open, 1 = closed
            d.ctrl[idx.gripper_actuator] = self.gripper_open + g * (self.gripper_closed
                                                                    - self.gripper_open)
        refs = self._prev_ref + self._ramp[:, None] * (cmd - self._prev_ref)  # (substeps, n)
        kv_refs = refs * self.controller.kv
        arm_act, torque = self._arm_actuator, self.controller.substep_torque
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        ctrl, torque_filter = d.ctrl, self.torque_filter
        # mj_step2 then mj_step1 (dm_control's order) does the work of one mj_step but leaves
        # positions, velocities and contacts consistent with the new qpos for the observation.
        for kv_ref in kv_refs:
            tau = torque(kv_ref)
            if torque_filter is not None:  # motor faults (modbot.faults), None otherwise
                self.last_commanded_torque = tau.copy()
                tau = torque_filter(tau)
            ctrl[arm_act] = tau
            step2(m, d)
            step1(m, d)
        self.last_ref = refs[-1]
        self._prev_ref = cmd

    @property
    def applied_torque(self) -> np.ndarray:
        """Arm motor torques MuJoCo applied at the last substep, after its clamps [N·m]."""
        return self.data.actuator_force[self.index.arm_actuator]

    def _bad_state_warnings(self) -> int:
        return int(self.data.warning.number[_BAD_STATE_WARNINGS].sum())

    def _observe(self) -> np.ndarray:
        self._pairs = None  # new physics state: contacts change
        d, idx, s, o = self.data, self.index, self._slices, self._obs
        q = d.qpos[idx.arm_qpos]
        o[s["joint_sin"]] = np.sin(q)
        o[s["joint_cos"]] = np.cos(q)
        o[s["joint_vel"]] = d.qvel[idx.arm_qvel]
        if "finger_pos" in s:
            o[s["finger_pos"]] = d.qpos[idx.gripper_qpos]
        o[s["hand_pos"]] = d.xpos[idx.tip_body]
        o[s["hand_quat"]] = _xyzw(d.xquat[idx.tip_body])
        # mj_objectVelocity gives (angular, linear) at the body frame origin (XBODY; BODY would
        # be the centre of mass), world-aligned.
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_XBODY, idx.tip_body,
                                 self._twist, 0)
        o[s["hand_linvel"]] = self._twist[3:]
        o[s["hand_angvel"]] = self._twist[:3]
        obj_pos, obj_quat = self._object_pose()
        name = self.object_name
        o[s[f"{name}_pos"]] = obj_pos
        o[s[f"{name}_quat"]] = obj_quat
        o[s[f"grip_minus_{name}"]] = d.site_xpos[idx.grip_site] - obj_pos
        self._observe_extras(o, s)
        return o.copy()

    @property
    def hand_twist(self) -> np.ndarray:
        """(linear [m/s], angular [rad/s]) velocity of the hand at the last observation."""
        return np.concatenate([self._twist[3:], self._twist[:3]])

    def render(self):
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        self._renderer.update_scene(self.data, camera="overview")
        return self._renderer.render()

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
        return qc[:3], _xyzw(qc[3:])

    def _observe_extras(self, o: np.ndarray, s: dict[str, slice]) -> None:
        pass

    def _task_reward(self, a: np.ndarray) -> tuple[float, dict[str, Any]]:
        raise NotImplementedError
