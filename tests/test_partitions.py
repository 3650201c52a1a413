"""Partition specs: the algebra (split/merge), validation errors, observation views, PettingZoo."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import modbot
from modbot.agents.partition import PartitionSpec, build_partition, load_partition_spec
from modbot.agents.views import build_views
from modbot.envs import make_env
from modbot.errors import UserError
from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.experiment import load_experiment_spec

PANDA_ACTIONS = tuple(f"panda_joint{i}" for i in range(1, 8)) + ("gripper",)
PARTITIONS = sorted(SCENARIOS_DIR.glob("partitions/*.yaml"))


@pytest.mark.parametrize("path", PARTITIONS, ids=lambda p: p.stem)
def test_split_then_merge_gives_the_action_back(path):
    spec, source = load_partition_spec(str(path))
    partition = build_partition(spec, PANDA_ACTIONS, source)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, len(PANDA_ACTIONS))
        parts = partition.split(action)
        np.testing.assert_array_equal(partition.merge(parts), action)
    # Disjoint and complete.
    all_indices = np.concatenate(partition.indices)
    assert sorted(all_indices.tolist()) == list(range(len(PANDA_ACTIONS)))


def _partition(tmp_path, text: str):
    path = tmp_path / "partition.yaml"
    path.write_text(text)
    spec, source = load_partition_spec(str(path))
    return build_partition(spec, PANDA_ACTIONS, source), str(path)


GOOD_B = "  B: {joints: [panda_joint5, panda_joint6, panda_joint7, gripper]}\n"


@pytest.mark.parametrize("text, fragments", [
    ("name: x\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3]}\n" + GOOD_B,
     ["['panda_joint4']", "belong to no agent"]),
    ("name: x\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, "
     "panda_joint5]}\n" + GOOD_B, ["'panda_joint5'", "both agents 'A'", "'B'"]),
    ("name: x\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint_4]}\n"
     + GOOD_B, ["'panda_joint_4'", "Did you mean 'panda_joint4'"]),
    ("name: x\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4], "
     "algorithm: ddpg}\n" + GOOD_B, ["agents.A.algorithm", "'ddpg'", "ppo, sac"]),
    ("name: x\nagents:\n  A: {joints: panda_joint1}\n" + GOOD_B, ["agents.A.joints"]),
    ("name: x\nagents:\n  A: {joints: [panda_joint1], observe: everything}\n" + GOOD_B,
     ["agents.A.observe", "full", "local"]),
    ("name: x\nagent:\n  A: {joints: [panda_joint1]}\n", ["unknown key 'agent'", "agents"]),
])
def test_bad_partition_files(tmp_path, text, fragments):
    with pytest.raises(UserError) as info:
        _partition(tmp_path, text)
    message = str(info.value)
    assert str(tmp_path / "partition.yaml") in message
    for fragment in fragments:
        assert fragment in message, message


def test_split_head_needs_identical_agents(tmp_path):
    with pytest.raises(UserError, match="same algorithm"):
        _partition(tmp_path, "name: x\nlearners: split_head\nagents:\n  A: {joints: [panda_joint1, "
                   "panda_joint2, panda_joint3, panda_joint4], algorithm: ppo}\n" + GOOD_B)


def test_bad_hyperparameter_name_lists_the_valid_ones(tmp_path):
    from modbot.train.algorithms import resolve_hyperparameters

    with pytest.raises(UserError, match="Did you mean 'learning_rate'"):
        resolve_hyperparameters("sac", "faithful", {"learnig_rate": 1e-3}, "agents.A")


def test_experiment_with_unknown_partition(tmp_path):
    from modbot.train.system import build_system

    path = tmp_path / "exp.yaml"
    path.write_text("name: x\npartition: two-sacs\n")
    spec, _ = load_experiment_spec(str(path))
    with pytest.raises(UserError, match="Did you mean 'two-sac'"):
        build_system(spec)


def test_local_view_holds_own_joints_hand_and_object():
    env = make_env("paper")
    spec = PartitionSpec.model_validate({"name": "x", "agents": {
        "A": {"joints": list(PANDA_ACTIONS[:4]), "observe": "local"},
        "B": {"joints": list(PANDA_ACTIONS[4:]), "observe": "local",
              "observe_previous_actions": True}}})
    partition = build_partition(spec, PANDA_ACTIONS, "test")
    views = build_views(spec, partition, env.observation_slices, env.robot.arm_joints)
    obs, _ = env.reset(seed=0)
    previous = np.arange(8) / 10
    a = views["A"](obs, previous)
    slices = {s.name: s.as_slice() for s in env.observation_slices}
    np.testing.assert_array_equal(a[:4], obs[slices["joint_sin"]][:4])
    np.testing.assert_array_equal(a[-23:], obs[23:46])  # hand + cube, all of it
    assert a.size == 3 * 4 + 23
    b = views["B"](obs, previous)
    assert b.size == 3 * 3 + 2 + 23 + 4  # own 3 joints, fingers, hand + cube, A's 4 actions
    np.testing.assert_array_equal(b[-4:], previous[:4])


@pytest.mark.parametrize("experiment", ["paper/two-sac", "three-sac", "paper/centralized-sac"])
def test_pettingzoo_parallel_api(experiment):
    env = modbot.make_parallel_env(str(SCENARIOS_DIR / "experiments" / f"{experiment}.yaml"))
    parallel_api_test(env, num_cycles=30)
