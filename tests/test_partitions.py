"""Partition specs: the algebra (split/merge), validation errors, observation views, PettingZoo."""

from __future__ import annotations

import re
import shutil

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
# The DoFs of the other arms' partitions (ur5-*, xarm7-*), named by their file's prefix.
ACTIONS = {"ur5": ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                   "wrist_2_joint", "wrist_3_joint", "gripper"),
           "xarm7": tuple(f"joint{i}" for i in range(1, 8)) + ("gripper",)}


@pytest.mark.parametrize("path", PARTITIONS, ids=lambda p: p.stem)
def test_split_then_merge_gives_the_action_back(path):
    actions = ACTIONS.get(path.stem.split("-")[0], PANDA_ACTIONS)
    spec, source = load_partition_spec(str(path))
    partition = build_partition(spec, actions, source)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, len(actions))
        parts = partition.split(action)
        np.testing.assert_array_equal(partition.merge(parts), action)
    # Disjoint and complete.
    all_indices = np.concatenate(partition.indices)
    assert sorted(all_indices.tolist()) == list(range(len(actions)))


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


def test_every_preset_value_satisfies_its_rule():
    """The presets themselves pass the checks a user's values get (hyperparameters.RULES),
    and every key a preset sets has a rule."""
    from modbot.train.algorithms import ALGORITHMS, resolve_hyperparameters
    from modbot.train.hyperparameters import RULES, valid

    for name, entry in ALGORITHMS.items():
        for preset, values in entry.presets.items():
            for key, value in values.items():
                assert key in RULES[name] and valid(RULES[name][key], value), (name, preset, key)
            assert resolve_hyperparameters(name, preset, dict(values), "t") == values
    with pytest.raises(UserError, match="batch_size: 512 is more than buffer_size 100"):
        resolve_hyperparameters("sac", "learn", {"batch_size": 512, "buffer_size": 100}, "t")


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


def test_a_local_view_observes_its_own_joints_residuals_and_a_full_one_all():
    """The fault-aware observation (task preset learn_aware): the momentum observer's
    residual of each arm joint is in the observation; a `local` agent sees its own joints'
    residuals only (the running estimate of what changed at its joints), a `full` one all."""
    env = make_env("learn_aware")
    spec = PartitionSpec.model_validate({"name": "x", "agents": {
        "A": {"joints": list(PANDA_ACTIONS[:4]), "observe": "local"},
        "B": {"joints": list(PANDA_ACTIONS[4:]), "observe": "full"}}})
    partition = build_partition(spec, PANDA_ACTIONS, "test")
    views = build_views(spec, partition, env.observation_slices, env.robot.arm_joints)
    obs, _ = env.reset(seed=0)
    for _ in range(5):  # residuals away from 0
        obs, *_ = env.step(env.action_space.sample() * 0 + 0.5)
    slices = {s.name: s.as_slice() for s in env.observation_slices}
    residual = obs[slices["residual"]]
    assert residual.shape == (7,) and np.abs(residual).max() > 0
    a, b = views["A"](obs, np.zeros(8)), views["B"](obs, np.zeros(8))
    assert b.size == obs.size
    assert a.size == 3 * 4 + 23 + 4  # own sin, cos, velocity; hand + cube; own 4 residuals
    np.testing.assert_array_equal(a[-4:], residual[:4])
    assert not set(map(float, residual[4:])) & set(map(float, a[12:]))  # no other joint's


HAS_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None
STEPS = [pytest.param("compiled", marks=pytest.mark.skipif(
    not HAS_CC, reason="no C compiler: the PettingZoo view runs its Python step here")), "python"]


def _parallel(experiment: str, step: str):
    path = experiment if experiment.endswith(".yaml") else str(
        SCENARIOS_DIR / "experiments" / f"{experiment}.yaml")
    env = modbot.make_parallel_env(path, compiled=step == "compiled")
    assert (env._compiled is not None) == (step == "compiled")
    return env


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("experiment", ["paper/two-sac", "three-sac", "paper/centralized-sac"])
def test_pettingzoo_parallel_api(experiment, step):
    parallel_api_test(_parallel(experiment, step), num_cycles=30)


def _interleaved_experiment(tmp_path) -> str:
    """Clusters that are not consecutive action ranges, local views, previous actions, weights."""
    (tmp_path / "partition.yaml").write_text(
        "name: interleaved\nagents:\n"
        "  A: {joints: [panda_joint1, panda_joint3, gripper], observe: local,"
        " observe_previous_actions: true, reward_terms: {reach_dist: 3.0, grasp: 0.5}}\n"
        "  B: {joints: [panda_joint2, panda_joint4, panda_joint5, panda_joint6, panda_joint7]}\n")
    path = tmp_path / "experiment.yaml"
    path.write_text(f"name: interleaved\nenv: default\npartition: {tmp_path / 'partition.yaml'}\n"
                    "train: {steps: 1000}\nevaluation: {every: 1000, episodes: 1}\nseed: 0\n")
    return str(path)


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("experiment", ["three-sac", "per-joint-sac", "paper/two-sac", "interleaved"])
def test_parallel_env_equals_the_plain_env_seen_through_each_view(experiment, step, tmp_path):
    """Every agent's observation is its view (ObservationView, a separate implementation) of the
    plain env's observation and of the previous joint action; rewards are the shared reward plus
    the agent's weighted terms; the episode ends for all agents at once."""
    if experiment == "interleaved":
        experiment = _interleaved_experiment(tmp_path)
    par = _parallel(experiment, step)
    plain = make_env(par.env.spec_config)
    spec = load_partition_spec(load_experiment_spec(experiment if experiment.endswith(".yaml")
                                                    else str(SCENARIOS_DIR / "experiments" /
                                                             f"{experiment}.yaml"))[0].partition)[0]
    rng = np.random.default_rng(1)
    observations, _ = par.reset(seed=3)
    obs, _ = plain.reset(seed=3)
    previous = np.zeros(8)
    for t in range(plain.episode_steps):
        for agent in par.possible_agents:
            np.testing.assert_array_equal(observations[agent], par.views[agent](obs, previous))
        action = rng.uniform(-1, 1, 8)
        parts = {a: p.astype(np.float32) if t % 2 else p  # float32 actions too (policies' dtype)
                 for a, p in par.partition.split(action).items()}
        observations, rewards, terminations, truncations, infos = par.step(parts)
        exact = par.partition.merge({a: np.asarray(p, dtype=np.float64) for a, p in parts.items()})
        obs, reward, terminated, truncated, info = plain.step(exact)
        previous = exact
        for agent in par.possible_agents:
            weights = spec.agents[agent].reward_terms
            expected = reward + sum((w - 1.0) * info["reward_terms"][k]
                                    for k, w in weights.items() if w != 1.0)
            assert rewards[agent] == pytest.approx(expected, abs=1e-12)
            assert (terminations[agent], truncations[agent]) == (terminated, truncated)
            assert infos[agent]["reward_terms"] == info["reward_terms"]
        if truncated:
            break
    assert truncated and par.agents == []


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
@pytest.mark.parametrize("experiment", ["three-sac", "interleaved"])
def test_compiled_step_equals_python_step_bit_for_bit(experiment, tmp_path):
    if experiment == "interleaved":
        experiment = _interleaved_experiment(tmp_path)
    compiled, python = _parallel(experiment, "compiled"), _parallel(experiment, "python")
    rng = np.random.default_rng(2)
    a, b = compiled.reset(seed=5)[0], python.reset(seed=5)[0]
    for t in range(compiled.env.episode_steps):
        for agent in compiled.possible_agents:
            assert a[agent].tobytes() == b[agent].tobytes()
        parts = compiled.partition.split(rng.uniform(-1, 1, 8))
        if t % 3 == 1:  # lists and float32 go through NumPy's assignment or the direct copy
            parts = {k: v.tolist() if k == compiled.possible_agents[0] else v.astype(np.float32)
                     for k, v in parts.items()}
        out_a, out_b = compiled.step(parts), python.step(parts)
        a, b = out_a[0], out_b[0]
        assert out_a[1] == out_b[1] and out_a[2:4] == out_b[2:4]  # rewards exactly equal
        if not compiled.agents:
            break
    assert compiled.agents == python.agents == []


@pytest.mark.parametrize("step", STEPS)
def test_parallel_env_bad_actions_are_clear_errors(step):
    par = _parallel("paper/two-sac", step)
    par.reset(seed=0)
    with pytest.raises(KeyError, match="B"):
        par.step({"A": np.zeros(4)})
    with pytest.raises(ValueError):
        par.step({"A": np.zeros(3), "B": np.zeros(4)})
    with pytest.raises(ValueError, match="NaN"):
        par.step({"A": np.full(4, np.nan), "B": np.zeros(4)})


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("faults", ["weak-joint3", "encoder-bias-shoulder", "delays",
                                    "agent-b-dropout"])
def test_parallel_env_runs_under_a_fault_scenario(faults, step):
    """Under faults (motor, sensor, delay, agent dropout) every agent sees its view of what the
    fault-injected gym env observes, and the trajectory is that env's."""
    from modbot.faults.scenario import FaultInjector, load_scenario

    path = str(SCENARIOS_DIR / "experiments" / "paper" / "two-sac.yaml")
    par = modbot.make_parallel_env(path, compiled=step == "compiled", faults=faults, fault_seed=4)
    plain_env = make_env(par.env.spec_config)
    plain = FaultInjector(plain_env, load_scenario(faults, plain_env), seed=4)
    rng = np.random.default_rng(7)
    observations, _ = par.reset(seed=2)
    obs, _ = plain.reset(seed=2)
    previous = np.zeros(8)
    for t in range(200):  # agent B drops out at step 150
        for agent in par.possible_agents:
            np.testing.assert_array_equal(observations[agent], par.views[agent](obs, previous))
        action = rng.uniform(-1, 1, 8)
        observations, rewards, *_ = par.step(par.partition.split(action))
        obs, reward, *_ = plain.step(action)
        previous = action
        assert rewards["A"] == reward
    np.testing.assert_array_equal(par.env.data.qpos, plain_env.data.qpos)
    # and the fault did act: without it, the same actions give other observations
    clean = make_env(par.env.spec_config)
    clean.reset(seed=2)
    for action in np.random.default_rng(7).uniform(-1, 1, (200, 8)):
        clean_obs, *_ = clean.step(action)
    assert not np.array_equal(clean_obs, obs)


def test_experiment_references_name_both_files_and_resolve_beside_the_experiment(tmp_path,
                                                                                monkeypatch):
    from modbot.train.system import build_system

    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "mine.yaml").write_text(
        (SCENARIOS_DIR / "partitions" / "two-sac.yaml").read_text().replace("name: two-sac",
                                                                           "name: mine"))
    path = folder / "exp.yaml"
    path.write_text("name: x\nenv: default\npartition: mine.yaml\n")
    monkeypatch.chdir(tmp_path)  # not the experiment's folder: the path is relative to its file
    system = build_system(load_experiment_spec(str(path))[0])
    assert system.partition_spec.name == "mine"
    # a broken reference names the experiment file, its key, and the file it refers to
    (folder / "mine.yaml").write_text("name: mine\nagents: {A: {joints: [nope]}, B: 3}\n")
    with pytest.raises(UserError) as err:
        build_system(load_experiment_spec(str(path))[0])
    message = str(err.value)
    assert f"{path}: key 'partition' ('mine.yaml')" in message and "mine.yaml" in message
    path.write_text("name: x\nenv: no-such-task\npartition: two-sac\n")
    with pytest.raises(UserError, match=rf"{path}: key 'env' \('no-such-task'\): No tasks scenario"):
        build_system(load_experiment_spec(str(path))[0])


def test_a_reward_weight_on_a_term_the_env_does_not_pay_is_an_error(tmp_path):
    from modbot.train.system import build_system

    (tmp_path / "p.yaml").write_text(
        "name: p\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4],"
        " reward_terms: {reach_distance: 2.0}}\n"
        "  B: {joints: [panda_joint5, panda_joint6, panda_joint7, gripper]}\n")
    path = tmp_path / "e.yaml"
    path.write_text(f"name: e\nenv: default\npartition: {tmp_path / 'p.yaml'}\n")
    with pytest.raises(UserError, match=r"agents\.A\.reward_terms\.reach_distance.*reach_dist"):
        build_system(load_experiment_spec(str(path))[0])


@pytest.mark.parametrize("key, value, fragment", [
    ("learning_rate", "3e-4", "a number"), ("learning_rate", -1e-3, "0 < x"),
    ("gamma", float("nan"), "0 ≤ x ≤ 1"), ("batch_size", 256.5, "whole number"),
    ("net_arch", [64, 0], "layer sizes"), ("net_arch", "64,64", "layer sizes"),
    # issue 27's members: strings are no bools, bools no counts, no zero sizes, γ ≤ 1
    ("critic_layer_norm", "false", "true or false"), ("ent_coef", "banana", "'auto'"),
    ("ent_coef", "auto_-1", "'auto_"), ("train_freq", 0, "1 ≤ x"), ("gamma", 7, "≤ 1"),
    ("batch_size", 0, "1 ≤ x"), ("buffer_size", 0, "1 ≤ x"), ("gradient_steps", True, "whole"),
    ("target_q_clamp", 0, "0 < x"), ("optimize_memory_usage", True, "unknown"),
])
def test_hyperparameter_values_of_the_wrong_kind_are_errors(key, value, fragment):
    from modbot.train.algorithms import resolve_hyperparameters

    pattern = (rf"agents\.A: unknown sac hyper-parameter '{key}'" if fragment == "unknown"
               else rf"agents\.A: hyper-parameter {key}:.*{re.escape(fragment)}")
    with pytest.raises(UserError, match=pattern):
        resolve_hyperparameters("sac", "faithful", {key: value}, "agents.A")
    assert resolve_hyperparameters("sac", "faithful", {"learning_rate": 1e-3},
                                   "agents.A")["learning_rate"] == 1e-3


@pytest.mark.parametrize("all_agents, fragment", [
    ("{hyperparameters: {critic_layer_norm: 'false'}}", "critic_layer_norm: 'false' should be true"),
    ("{hyperparameters: {tau: 2.0}}", "tau: 2.0 should be a number"),
    ("{preset: lern}", "unknown sac preset 'lern'.*Did you mean 'learn'"),
])
def test_a_bad_all_agents_setting_names_the_experiment_file_not_the_partition(
        tmp_path, all_agents, fragment):
    """`all_agents` is merged into every agent of the partition; its errors name the
    experiment's file and key, where the fix goes (they named the partition file)."""
    from modbot.train.system import build_system

    path = tmp_path / "e.yaml"
    path.write_text(f"name: e\nenv: learn\npartition: two-sac\nall_agents: {all_agents}\n")
    spec, _ = load_experiment_spec(str(path))
    with pytest.raises(UserError, match=rf"{re.escape(str(path))}: key 'all_agents' "
                                        rf"\(agent A\): .*{fragment}") as err:
        build_system(spec)
    assert "partitions/two-sac.yaml" not in str(err.value)


def test_the_training_system_weighs_each_agents_terms_as_the_parallel_env_does():
    """One per-agent reward (agents.partition.weighted_reward) for the training system's
    transitions and its demonstrations: Σ_k w_k·term_k, computed here from the terms alone."""
    from modbot.agents.partition import weighted_reward
    from modbot.train.system import build_system

    spec, _ = load_experiment_spec("three-sac")
    system = build_system(spec)
    weighted = [s for s in system.slots if s.reward_weights]
    assert weighted, "three-sac weighs some agent's terms: the case this test is about"
    env = system.env
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape[0]))
        terms = info["reward_terms"]
        for slot in system.slots:
            expected = sum(v * slot.reward_weights.get(k, 1.0) for k, v in terms.items())
            assert system.agent_reward(slot, reward, terms) == pytest.approx(expected, abs=1e-9)
    # The same formula over a demonstration's arrays (one value per transition).
    terms = {k: rng.normal(size=5) for k in env.reward_term_names}
    rewards = sum(terms.values())
    for slot in weighted:
        np.testing.assert_allclose(
            weighted_reward(rewards, terms, slot.reward_weights),
            sum(v * slot.reward_weights.get(k, 1.0) for k, v in terms.items()), atol=1e-12)


def test_an_unknown_key_in_an_agent_lists_the_agent_keys(tmp_path):
    # A key inside one agent's mapping (agents.A.…) once listed no valid keys at all.
    path = tmp_path / "p.yaml"
    path.write_text("name: p\nagents:\n  A: {joints: [panda_joint1], algorithm: sac, bogus: 1}\n")
    with pytest.raises(UserError, match=r"unknown key 'agents\.A\.bogus'\. Valid choices: "
                                        r"algorithm, .*joints"):
        load_partition_spec(str(path))


def test_demonstrations_on_a_ppo_partition_name_the_experiment_file(tmp_path):
    from modbot.train.system import build_system

    path = tmp_path / "e.yaml"
    path.write_text("name: e\nenv: learn\npartition: two-ppo\ndemonstrations: {episodes: 2}\n")
    spec, _ = load_experiment_spec(str(path))
    with pytest.raises(UserError, match=rf"^{re.escape(str(path))}: key 'demonstrations'"):
        build_system(spec)


@pytest.mark.parametrize("agents_yaml, fragment", [
    ("all_agents: {hyperparameters: {critic_layer_norm: 'false'}}\n",
     "key 'all_agents' (agent A): hyper-parameter critic_layer_norm: 'false' should be true"),
    ("all_agents: {hyperparameters: {use_sde: true}}\n", "use_sde: modbot's SAC has no"),
    ("", "key 'partition' ('bad'): "),
])
def test_modbot_train_refuses_bad_hyperparameters_before_importing_torch(tmp_path, agents_yaml,
                                                                          fragment):
    """Issue 27: a user's config error costs well under a second. `modbot train` checks every
    learner's hyper-parameters (the partition file's too) before torch and SB3 are imported."""
    import subprocess
    import sys

    (tmp_path / "bad.yaml").write_text(
        "name: bad\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, "
        "panda_joint4], hyperparameters: {gamma: 7}}\n  B: {joints: [panda_joint5, "
        "panda_joint6, panda_joint7, gripper]}\n")
    partition = "two-sac" if agents_yaml else str(tmp_path / "bad.yaml")
    path = tmp_path / "e.yaml"
    path.write_text(f"name: e\nenv: learn\npartition: {partition}\n{agents_yaml}")
    code = ("import sys\nfrom modbot.cli.main import main\ncode = main(['train', sys.argv[1]])\n"
            "print('torch' in sys.modules, 'stable_baselines3' in sys.modules, code)")
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.stdout.split() == ["False", "False", "2"], r.stdout + r.stderr
    assert fragment.replace("'bad'", repr(partition)) in r.stderr and "Traceback" not in r.stderr
