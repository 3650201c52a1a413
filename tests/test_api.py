"""The Python API (modbot/api.py, docs/api.md) on the shipped two-agent policy: the same
figures as the CLI, a user's own loop that reproduces them, fault injection from a name or a
dict, and clear errors (modbot.UserError) for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import modbot

SHIPPED = Path(modbot.__file__).parent / "examples" / "grasp-two-sac"


@pytest.fixture(scope="module")
def policy():
    return modbot.load_policy(SHIPPED)


def test_a_loaded_policy_names_its_agents_and_acts(policy):
    assert policy.partition == {
        "A": ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4"],
        "B": ["panda_joint5", "panda_joint6", "panda_joint7", "gripper"]}
    env = policy.make_env()
    obs, _ = env.reset(seed=0)
    policy.reset()
    action = policy.act(obs)
    assert action.shape == (8,) and np.all(np.abs(action) <= 1.0)
    policy.reset()
    assert np.array_equal(policy.act(obs), action)  # deterministic by default
    policy.reset()
    sampled = [policy.act(obs, deterministic=False) for _ in range(3)]
    assert not np.allclose(sampled[0], action)
    with pytest.raises(modbot.UserError, match="expects"):
        policy.act(obs[:10])


def test_evaluate_gives_the_cli_figures_and_a_users_loop_reproduces_them(policy):
    result = modbot.evaluate(policy, episodes=3, seed=40)
    done = subprocess.run([sys.executable, "-m", "modbot.cli.main", "evaluate", str(SHIPPED),
                           "--episodes", "3", "--seed", "40", "--json"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    cli = json.loads(done.stdout)
    assert result["success_rate"] == cli["success_rate"]
    np.testing.assert_allclose([e["return"] for e in result["episodes"]],
                               [e["return"] for e in cli["episodes"]], rtol=1e-9)
    # A loop of one's own, with the success definition of the docs: success at the last step.
    env = policy.make_env()
    for episode in result["episodes"]:
        obs, _ = env.reset(seed=episode["seed"])
        policy.reset(episode["seed"])
        total, info = 0.0, {}
        while True:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            total += reward
            if terminated or truncated:
                break
        assert total == pytest.approx(episode["return"], rel=1e-9)
        assert bool(info["success"]) == episode["success"]


def test_inject_by_name_or_dict_and_evaluate_under_faults(policy, tmp_path):
    env = modbot.inject(policy.make_env(), "weak-elbow", seed=1)
    env.reset(seed=0)
    assert [type(f).name for f in env.active] == ["weak_motor"]
    spec = {"name": "mine", "faults": [{"type": "locked_joint",
                                        "params": {"joint": "panda_joint2"}, "onset_step": 5}]}
    env = modbot.inject(policy.make_env(), spec)
    env.reset(seed=0)
    assert env.active == []
    for _ in range(6):
        _, _, _, _, info = env.step(np.zeros(8))
    assert info["faults"] == ["locked_joint"]
    with pytest.raises(modbot.UserError, match="unknown joint 'panda_joint9'"):
        modbot.inject(policy.make_env(), {"name": "bad", "faults": [
            {"type": "weak_motor", "params": {"joint": "panda_joint9"}}]})
    faulted = modbot.evaluate(policy, faults="weak-elbow", episodes=2, seed=0)
    assert set(faulted) >= {"nominal", "faulted", "success_rate", "episodes"}
    trace = modbot.record(policy, tmp_path / "t.rrd", faults="weak-elbow", episodes=1)
    assert (tmp_path / "t.rrd").is_file() and trace["faults"] == "weak-elbow"


def test_export_writes_what_the_cli_writes_and_plain_sb3_opens_it(policy, tmp_path):
    from stable_baselines3 import SAC

    result = modbot.export(policy, "sb3", out=tmp_path / "sb3")
    spec = json.loads((tmp_path / "sb3" / "export.json").read_text())
    assert sorted(Path(f).name for f in result["files"]) == sorted(
        a["file"] for a in spec["agents"]) == ["A.zip", "B.zip"]
    agent = spec["agents"][0]
    model = SAC.load(tmp_path / "sb3" / agent["file"], device="cpu")
    assert model.observation_space.shape == (len(agent["input_indices"]),)
    onnx = modbot.export(str(SHIPPED), out=tmp_path / "onnx")  # a run folder works too
    assert sorted(Path(f).name for f in onnx["files"]) == ["A.onnx", "B.onnx", "policy.onnx"]
    with pytest.raises(modbot.UserError, match="'onnx', 'sb3'"):
        modbot.export(policy, "tflite")


def test_bad_runs_are_user_errors(tmp_path):
    with pytest.raises(modbot.UserError):
        modbot.load_policy(tmp_path)
    with pytest.raises(modbot.UserError, match="load_policy or 'scripted'"):
        modbot.evaluate(42)


def test_every_public_name_is_documented():
    doc = (Path(modbot.__file__).parents[1] / "docs" / "api.md").read_text()
    for name in modbot.__all__:
        obj = getattr(modbot, name)
        assert f"`{name}" in doc, f"docs/api.md does not document modbot.{name}"
        if callable(obj):
            assert obj.__doc__, f"modbot.{name} has no docstring"


def test_the_api_reference_builds_from_the_docstrings(tmp_path):
    pytest.importorskip("pdoc", reason="pdoc is a test dependency (pyproject)")
    sys.path.insert(0, str(Path(modbot.__file__).parents[1] / "tools"))
    try:
        from api_reference import build
    finally:
        sys.path.pop(0)
    pages = build(tmp_path)
    html = (tmp_path / "modbot" / "api.html").read_text()
    assert pages
    for name in ("load_policy", "inject", "evaluate", "record", "train_experiment",
                 "TrainedPolicy"):
        assert f'id="{name}"' in html, name
    assert "rad/s" in html  # the action's units, from TrainedPolicy's docstring


def test_partitions_from_python_are_checked_and_written(tmp_path):
    mine = modbot.Partition.from_agents(
        {"base": ["panda_joint1", "panda_joint2", "panda_joint3"],
         "rest": ["panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7", "gripper"]},
        name="mine", preset="learn")
    parts = mine.split(np.arange(8.0))
    assert parts["base"].tolist() == [0.0, 1.0, 2.0] and len(parts["rest"]) == 5
    np.testing.assert_array_equal(mine.merge(parts), np.arange(8.0))
    again = modbot.Partition.from_yaml(mine.to_yaml(tmp_path / "mine.yaml"))
    assert again.agents == mine.agents
    assert modbot.Partition.from_yaml("two-sac").agents["B"][-1] == "gripper"
    with pytest.raises(modbot.UserError, match="not an actuated DoF"):
        modbot.Partition.from_agents({"A": ["panda_joint1", "elbow"]})
    with pytest.raises(modbot.UserError, match="gripper"):  # a DoF left without an agent
        modbot.Partition.from_agents({"A": ["panda_joint1", "panda_joint2", "panda_joint3",
                                            "panda_joint4", "panda_joint5", "panda_joint6",
                                            "panda_joint7"]})
