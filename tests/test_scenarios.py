"""Contract test over every file in scenarios/: a new scenario is tested for free."""

from __future__ import annotations

import numpy as np
import pytest

from modbot.envs import make_env
from modbot.robot.chain import build_robot
from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.robot import load_robot_spec

TASKS = sorted(SCENARIOS_DIR.glob("tasks/*.yaml"))
ROBOTS = sorted(SCENARIOS_DIR.glob("robots/*.yaml"))


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.stem)
def test_robot_spec_builds(path):
    robot = build_robot(load_robot_spec(str(path)))
    assert robot.n_arm >= 1


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_task_preset_runs(path):
    env = make_env(str(path))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.spec_config.preset == path.stem  # the preset names itself after its file
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and not info["diverged"]
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
