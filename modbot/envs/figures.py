"""Env stage: the figures one episode of a modbot task gives, beyond its return and success.

The one episode loop (modbot.eval.rollout.run_episode) asks the env for its collectors
(`ManipulatorEnv.episode_figures`; a fault injector adds its own, modbot.faults.scenario) and
feeds each the reset's info, then every step's: `reset(info)`, `step(steps, info)` with the
number of steps taken so far, and `result()` → the figures, merged into the episode's record.
So a task or a fault brings its figures with it, and the loop knows none of them.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class TaskFigures:
    """The highest lift of the object [m] (0 where the task has none), the step count at the
    first grasp (None: never), and the largest arm velocity tracking error |q̇_ref − q̇| of any
    step [rad/s] (the controller's, whatever the task)."""

    def __init__(self, env):
        self.env = env  # the ManipulatorEnv (reads its reference and MuJoCo state)
        self.reset({})

    def reset(self, info: dict[str, Any]) -> None:
        self.max_lift, self.first_grasp, self.max_error = 0.0, None, 0.0

    def step(self, steps: int, info: dict[str, Any]) -> None:
        env = self.env
        self.max_lift = max(self.max_lift, float(info.get("lift", 0.0)))
        error = np.abs(env.last_ref - env.data.qvel[env.index.arm_qvel]).max()
        self.max_error = max(self.max_error, float(error))
        if info.get("grasp") and self.first_grasp is None:
            self.first_grasp = steps

    def result(self) -> dict[str, Any]:
        return {"lift_height": self.max_lift, "time_to_grasp": self.first_grasp,
                "max_tracking_error": self.max_error}
