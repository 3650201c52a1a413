"""Env stage: the paper's grasp-and-lift task (reward phases, grasp bonus, success rule).

Reward (docs/environment.md has the full table):
  reach phase: w·r_dist + w·r_vel + w·r_grip(opening)
  lift phase:  w·r_dist + w·r_vel + w·r_grip(closing) + w_grasp·[grasp] + w_success·[success]
The phase latches from reach to lift once the grip point is within `phase_switch_distance` of the
cube, effective from the next step; it never switches back.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from modbot.envs.manipulator import ManipulatorEnv
from modbot.envs.reward import GRASP_LIFT_TERMS, distance_reward, grip_reward, velocity_reward
from modbot.errors import UserError
from modbot.spec.env import EnvSpec


class GraspLiftEnv(ManipulatorEnv):
    reward_term_names = GRASP_LIFT_TERMS

    def __init__(self, spec: EnvSpec | None = None, **kwargs):
        super().__init__(spec, **kwargs)
        if not self.robot.has_gripper or len(self.index.pads) < 2:
            raise UserError(
                f"robot '{self.robot.name}' ({self.robot.urdf.path.name}) has no two-finger "
                "gripper: the grasp_lift task needs one. Use the 'reach' task for this arm, or "
                "name the finger joints with 'gripper_joints' in the robot spec.")
        self.lift_phase = False
        self._grasp = False

    def _reset_task(self, rng: np.random.Generator) -> None:
        self.lift_phase = False
        self._grasp = False

    def _reset_info(self) -> dict[str, Any]:
        return {"phase": "lift" if self.lift_phase else "reach", "success": False,
                "grasp": False}

    def _observe_extras(self, o: np.ndarray, s: dict[str, slice]) -> None:
        self._grasp = self.is_grasped()
        if "phase" in s:
            o[s["phase"]] = float(self.lift_phase)
        if "grasp" in s:
            o[s["grasp"]] = float(self._grasp)

    def is_success(self) -> bool:
        """Cube lifted `lift_height` above its start while grasped and clear of the table."""
        rule = self.spec_config.success
        if rule.require_grasp and not self._grasp:
            return False
        if rule.require_off_table and self.contact_between(self.index.cube_geom,
                                                           self.index.table_geom):
            return False
        return bool(self.cube_position[2] - self.cube_start[2] > rule.lift_height)

    def _task_reward(self, a: np.ndarray) -> tuple[float, dict[str, Any]]:
        w = self.spec_config.reward
        gap = self.grip_point - self.cube_position
        distance = math.sqrt(gap @ gap)  # [m]; np.linalg.norm costs twice as much
        r_dist = distance_reward(distance, w.dist_sharpness)
        r_vel = velocity_reward(self._twist, distance, w.vel_sharpness, w.vel_radius)
        a_grip = float(a[self.n_arm])
        success = self.is_success()
        terms = dict.fromkeys(GRASP_LIFT_TERMS, 0.0)
        if self.lift_phase:
            terms["lift_dist"] = w.lift_dist * r_dist
            terms["lift_vel"] = w.lift_vel * r_vel
            terms["lift_grip"] = w.lift_grip * grip_reward(a_grip, closing=True)
            terms["grasp"] = w.grasp * float(self._grasp)
            if w.lift_height and self._grasp:  # a named switch, off in the paper's presets
                lift = self.cube_position[2] - self.cube_start[2]  # [m]
                goal = self.spec_config.success.lift_height
                terms["lift_height"] = w.lift_height * min(1.0, max(0.0, lift / goal))
            terms["success"] = w.success * float(success)
        else:
            terms["reach_dist"] = w.reach_dist * r_dist
            terms["reach_vel"] = w.reach_vel * r_vel
            terms["reach_grip"] = w.reach_grip * grip_reward(a_grip, closing=False)
        phase = "lift" if self.lift_phase else "reach"
        if distance < w.phase_switch_distance:
            self.lift_phase = True  # takes effect from the next step
        info = {"reward_terms": terms, "success": success, "phase": phase, "grasp": self._grasp,
                "distance": distance, "lift": float(self.cube_position[2] - self.cube_start[2])}
        return float(sum(terms.values())), info
