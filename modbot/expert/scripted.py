"""Expert stage: a non-learning grasp-and-lift policy, observation → action, through the env's
own action interface.

Cartesian waypoints for the grip point (above the cube → down to it → close → lift) become
joint-velocity references by damped least squares on Pinocchio's Jacobian of the hand, with a
null-space pull back to the start posture. It reads only the observation (joint angles from their
sin/cos, cube pose, finger positions), so sensor faults reach it exactly as they reach a policy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError

PHASES = ("approach", "descend", "close", "lift")


@dataclass
class ExpertGains:
    position_gain: float = 6.0  # Cartesian P gain [1/s]
    rotation_gain: float = 4.0  # [1/s]
    max_speed: float = 0.30  # grip point speed limit [m/s]
    damping: float = 0.05  # damped least squares λ
    posture_gain: float = 0.5  # null-space pull to q0 [1/s]
    hover_height: float = 0.10  # approach point above the cube centre [m]
    lift_height: float = 0.20  # final grip point height above the cube start [m]
    approach_tolerance: float = 0.015  # [m]
    descend_tolerance: float = 0.006  # [m]
    close_steps: int = 35  # control steps to hold still while the fingers close


def _unwrap(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Angles from atan2 lie in (−π, π]; put each back inside its joint range where it can be."""
    q = q.copy()
    q[q < lower] += 2 * np.pi
    q[q > upper] -= 2 * np.pi
    return q


def _yaw(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class ScriptedExpert:
    """`act(obs)` returns an action in [−1, 1]; call `reset()` at each episode start."""

    def __init__(self, env: ManipulatorEnv, gains: ExpertGains | None = None):
        base = env.unwrapped
        # The user's choice of preset (a command's --config, an experiment's env): theirs to fix.
        if base.spec_config.task != "grasp_lift":
            raise UserError(f"the scripted expert solves the grasp_lift task, not "
                             f"'{base.spec_config.task}' (preset '{base.spec_config.preset}'); "
                             "use a grasp_lift preset (default, paper, paper_code, learn)")
        if not base.robot.has_gripper:
            raise UserError("the scripted expert solves grasp_lift and needs a gripper; robot "
                            f"'{base.spec_config.robot}' has none")
        self.gains = gains or ExpertGains()
        self.robot = base.robot
        self.slices = {s.name: s.as_slice() for s in base.observation_slices}
        pin_robot = base.assembly.pin_robot
        self.model = pin_robot.model
        self.data = self.model.createData()
        self.v_index = pin_robot.v_index
        self.hand_frame = self.model.getFrameId(self.robot.tip_link)
        # Grip point in the hand frame, as built into the MuJoCo world.
        self.grip_offset = base.model.site_pos[base.index.grip_site].copy()
        # Pinocchio's root is the robot base; the world frame is a translation away.
        self.base_position = np.array(self.robot.spec.base_position)
        self.velocity_scale = base.velocity_scale
        self.control_dt = base.control_dt
        self.n = self.robot.n_arm
        self.q0 = self.robot.q0
        self.reset()

    def reset(self) -> None:
        self.phase = "approach"
        self.phase_steps = 0
        self.cube_start: np.ndarray | None = None

    def _set_phase(self, phase: str) -> None:
        self.phase, self.phase_steps = phase, 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        s, g = self.slices, self.gains
        q_arm = _unwrap(np.arctan2(obs[s["joint_sin"]], obs[s["joint_cos"]]),
                        self.robot.arm_lower, self.robot.arm_upper)
        q = np.zeros(self.model.nq)
        q[self.v_index[: self.n]] = q_arm
        q[self.v_index[self.n:]] = obs[s["finger_pos"]]
        cube = obs[s["cube_pos"]]
        if self.cube_start is None:
            self.cube_start = cube.copy()
        pin.framesForwardKinematics(self.model, self.data, q)
        hand = self.data.oMf[self.hand_frame]
        grip = self.base_position + hand.translation + hand.rotation @ self.grip_offset
        hover = cube + np.array([0.0, 0.0, g.hover_height])
        error = {"approach": hover, "descend": cube, "close": cube,
                 "lift": self.cube_start + np.array([0.0, 0.0, g.lift_height])}
        target = error[self.phase]
        distance = float(np.linalg.norm(target - grip))
        self.phase_steps += 1
        if self.phase == "approach" and distance < g.approach_tolerance:
            self._set_phase("descend")
        elif self.phase == "descend" and distance < g.descend_tolerance:
            self._set_phase("close")
        elif self.phase == "close" and self.phase_steps >= g.close_steps:
            self._set_phase("lift")
        target = error[self.phase]
        close = self.phase in ("close", "lift")
        if self.phase == "close":
            target = grip  # hold still while the fingers close

        # Desired twist of the grip point: P control, speed-limited.
        v = g.position_gain * (target - grip)
        speed = np.linalg.norm(v)
        if speed > g.max_speed:
            v *= g.max_speed / speed
        R_target = _rot_z(self._target_yaw(obs[s["cube_quat"]], hand.rotation)) @ np.diag(
            [1.0, -1.0, -1.0])
        w = g.rotation_gain * pin.log3(R_target @ hand.rotation.T)

        # Jacobian of the grip point: hand Jacobian shifted by r = R·offset (world-aligned).
        J = pin.computeFrameJacobian(self.model, self.data, q, self.hand_frame,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, self.v_index[: self.n]]
        r = hand.rotation @ self.grip_offset
        J_grip = J.copy()
        J_grip[:3] -= pin.skew(r) @ J[3:]
        JJt = J_grip @ J_grip.T + g.damping ** 2 * np.eye(6)
        J_pinv = J_grip.T @ np.linalg.solve(JJt, np.eye(6))
        qd = J_pinv @ np.concatenate([v, w])
        qd += (np.eye(self.n) - J_pinv @ J_grip) @ (g.posture_gain * (self.q0 - q_arm))
        action = np.zeros(self.n + 1)
        action[: self.n] = np.clip(qd / self.velocity_scale, -1.0, 1.0)
        action[self.n] = 1.0 if close else -1.0
        return action

    @staticmethod
    def _target_yaw(cube_quat_xyzw: np.ndarray, hand_rotation: np.ndarray) -> float:
        """Cube yaw modulo 90°, chosen closest to the hand's current yaw (fingers face a side)."""
        cube_yaw = _yaw(cube_quat_xyzw)
        hand_yaw = float(np.arctan2(hand_rotation[1, 0], hand_rotation[0, 0]))
        k = np.round((hand_yaw - cube_yaw) / (np.pi / 2))
        return cube_yaw + k * np.pi / 2
