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


@pytest.mark.parametrize("name", ["../../escape", "/tmp/abs", "a/b", ".hidden", "x" * 101, ""])
@pytest.mark.parametrize("kind", ["experiment", "partition", "agent", "sweep"])
def test_names_that_become_paths_must_be_safe(tmp_path, kind, name):
    """Experiment, partition, agent and sweep names name files and folders: a name
    that could write outside its folder is a clear error naming the file and the key."""
    import yaml as _yaml

    from modbot.errors import UserError
    from modbot.spec.base import validate
    from modbot.spec.experiment import ExperimentSpec
    from modbot.spec.faults import SweepSpec
    from modbot.spec.partition import PartitionSpec

    data = {
        "experiment": (ExperimentSpec, {"name": name, "env": "default", "partition": "two-sac"}),
        "partition": (PartitionSpec, {"name": name, "agents": {"A": {"joints": ["gripper"]}}}),
        "agent": (PartitionSpec, {"name": "p", "agents": {name: {"joints": ["gripper"]}}}),
        "sweep": (SweepSpec, {"name": name, "cells": [{"type": "locked_joint"}]}),
    }
    model, content = data[kind]
    path = tmp_path / "file.yaml"
    path.write_text(_yaml.safe_dump(content))
    with pytest.raises(UserError) as err:
        validate(model, content, str(path))
    message = str(err.value)
    assert str(path) in message and "safe name" in message and "no path separators" in message


def test_scenario_names_become_safe_file_names():
    from modbot.spec.base import SAFE_NAME_PATTERN, safe_file_name

    import re
    for text in ["../../x", "/abs/path", "weak_motor scale=0.5 @ panda_joint4", ".hidden", "",
                 "é" * 200]:
        name = safe_file_name(text)
        assert re.fullmatch(SAFE_NAME_PATTERN, name), (text, name)
        assert "/" not in name and not name.startswith(".")


@pytest.mark.parametrize("overrides, key", [
    ({"reward": {"grasp": float("nan")}}, "reward.grasp"),
    ({"reward": {"success": float("inf")}}, "reward.success"),
])
def test_no_nan_or_infinity_in_any_number(overrides, key):
    from modbot.errors import UserError
    from modbot.spec.env import load_env_spec

    with pytest.raises(UserError, match=key.replace(".", r"\.")):
        load_env_spec("default", overrides)


@pytest.mark.parametrize("seed", [-1, 2**32, 10**20])
def test_seeds_outside_what_numpy_and_torch_take_are_errors(tmp_path, seed):
    from modbot.errors import UserError
    from modbot.spec.experiment import load_experiment_spec

    path = tmp_path / "e.yaml"
    path.write_text(f"name: e\nenv: default\npartition: two-sac\nseed: {seed}\n")
    with pytest.raises(UserError, match=rf"{path}.*key 'seed'"):
        load_experiment_spec(str(path))
    assert load_experiment_spec(str(path), {"seed": 2**32 - 1})[0].seed == 2**32 - 1


@pytest.mark.parametrize("content, fragment", [
    ("name: p\nagents:\n  A: {joints: [gripper]}\n  A: {joints: [panda_joint1]}\n", "appears twice"),
    (b"name: \xff\xfe\x00bad\n", "not a UTF-8 text file"),
    ("- a\n- b\n", "top level must be a mapping"),
    ("name: [unclosed\n", "not valid YAML"),
    # a mapping, a list or a date as a key: no config key is one (a mapping was a TypeError)
    ("name: p\nagents: {{}}\n", "a key must be a name, not a dict"),
    ("name: p\n? [a, b]\n: 1\n", "a key must be a name, not a list"),
    ("name: p\n2020-01-01: 1\n", "a key must be a name, not a date"),
])
def test_files_that_are_not_what_they_claim(tmp_path, content, fragment):
    from modbot.errors import UserError
    from modbot.spec.partition import load_partition_spec

    path = tmp_path / "p.yaml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(UserError, match=fragment) as err:
        load_partition_spec(str(path))
    assert str(path) in str(err.value)
