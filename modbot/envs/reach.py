"""Env stage: the reach task: bring the grip point to a target above the cube's start.

For arms without a gripper, and as a cheap learning task for tests. Same robot, controller and
observation layout as grasp-and-lift, with the object slot holding the target.
Reward: reach_dist·(1 − tanh(k·d)) + success·[d < reach_tolerance].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from modbot.envs.manipulator import ManipulatorEnv
from modbot.envs.reward import REACH_TERMS, distance_reward

_IDENTITY_XYZW = np.array([0.0, 0.0, 0.0, 1.0])


class ReachEnv(ManipulatorEnv):
    object_name = "target"
    reward_term_names = REACH_TERMS

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.target = self._nominal_target()

    def _nominal_target(self) -> np.ndarray:
        return self.nominal_cube_pos + np.array([0.0, 0.0, self.spec_config.reach_height])

    def _reset_task(self, rng: np.random.Generator) -> None:
        spread = self.spec_config.start_noise.reach_target
        self.target = self._nominal_target() + rng.uniform(-spread, spread, 3)

    def _reset_info(self) -> dict[str, Any]:
        return {"success": False, "target": self.target.copy()}

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.target, _IDENTITY_XYZW

    def _task_reward(self, a: np.ndarray) -> tuple[float, dict[str, Any]]:
        w, rule = self.spec_config.reward, self.spec_config.success
        distance = float(np.linalg.norm(self.grip_point - self.target))
        success = distance < rule.reach_tolerance
        terms = {"reach_dist": w.reach_dist * distance_reward(distance, w.dist_sharpness),
                 "success": w.success * float(success)}
        info = {"reward_terms": terms, "success": success, "distance": distance}
        return float(sum(terms.values())), info
