"""Training on real SB3 with tiny budgets: every experiment trains, save → load round trips,
same seed → same metrics, resume continues, and the split policy's log-prob is a sum of parts."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import yaml
import pytest
import torch as th

from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.experiment import load_experiment_spec
from modbot.train.learners import PpoLearner, SacLearner
from modbot.train.runs import system_from_run
from modbot.train.trainer import Trainer, TrainingInterrupted

EXPERIMENTS = sorted(SCENARIOS_DIR.glob("experiments/**/*.yaml"))
TINY = {"train": {"steps": 600, "checkpoint_every": 600},
        "evaluation": {"every": 600, "episodes": 1}}


def _train(path, out, overrides=TINY, steps=None):
    spec, _ = load_experiment_spec(str(path), overrides)
    if spec.train.faults is not None:  # fault-randomized training builds its own envs
        from modbot.faults.randomized import fault_trainer

        trainer = fault_trainer(spec, out, progress=False)
    else:
        trainer = Trainer(spec, out, progress=False)
    return trainer, trainer.train(steps or spec.train.steps)


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: str(p.relative_to(SCENARIOS_DIR)))
def test_every_experiment_trains_and_round_trips(path, tmp_path):
    th.manual_seed(0)
    overrides = TINY
    if yaml.safe_load(path.read_text()).get("demonstrations"):  # a test-sized set of them
        overrides = {**TINY, "demonstrations": {"episodes": 2}}
    trainer, result = _train(path, tmp_path / "run", overrides)
    assert result["steps"] == 600
    run = tmp_path / "run"
    for name in ("config.yaml", "versions.json", "metrics.csv", "seed.txt"):
        assert (run / name).is_file()
    assert json.loads((run / "versions.json").read_text())["mujoco"].startswith("4.")
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [0, 600]
    # Every learner trained at least once (SAC after its 600-step episode, PPO after 600 steps),
    # but the ones a transfer froze (experiment key `transfer`), which never do.
    trained = {l.name for l in trainer.system.learners if l.losses}
    assert trained == {l.name for l in trainer.system.learners} - trainer.frozen, \
        "a learner that should train took no gradient step, or a frozen one did"
    # Save → load gives identical deterministic actions.
    restored, _ = system_from_run(run)
    env = trainer.system.env
    obs, _ = env.reset(seed=123)
    trainer.system.reset_episode()
    restored.reset_episode()
    for step in range(5):
        a = trainer.system.act_deterministic(obs, step)
        b = restored.act_deterministic(obs, step)
        np.testing.assert_array_equal(a, b)
        obs, *_ = env.step(a)


def test_same_seed_same_metrics(tmp_path):
    path = SCENARIOS_DIR / "experiments" / "paper" / "two-sac.yaml"
    overrides = {"train": {"steps": 1200, "checkpoint_every": 1200},
                 "evaluation": {"every": 600, "episodes": 1}}
    def results(run):  # every column but the wall time
        with (run / "metrics.csv").open() as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    rows = []
    for i in range(2):
        _train(path, tmp_path / f"run{i}", overrides)
        rows.append(results(tmp_path / f"run{i}"))
    assert rows[0] == rows[1]
    _train(path, tmp_path / "other", {**overrides, "seed": 1})
    assert results(tmp_path / "other") != rows[0]


def test_resume_continues_the_step_counter_and_the_curve(tmp_path):
    path = SCENARIOS_DIR / "experiments" / "paper" / "sac-ppo.yaml"
    overrides = {"train": {"steps": 1200, "checkpoint_every": 600},
                 "evaluation": {"every": 600, "episodes": 1}}
    _train(path, tmp_path / "run", overrides)
    spec, _ = load_experiment_spec(str(path), {**overrides, "train": {"steps": 1800,
                                                                       "checkpoint_every": 600}})
    trainer = Trainer(spec, tmp_path / "run", resume=True, progress=False)
    assert trainer.step == 1200
    buffer = trainer.system.slots[0].learner.model.replay_buffer
    assert buffer.size() == 1200  # the replay buffer came back with the checkpoint
    trainer.train(1800)
    with (tmp_path / "run" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["step"]) for r in rows]
    assert steps == [0, 600, 1200, 1800]
    # every episode of every evaluation, on the same seeds, agreeing with metrics.csv
    log = [json.loads(l) for l in (tmp_path / "run" / "evaluations.jsonl").read_text().splitlines()]
    assert [e["step"] for e in log] == steps
    assert all(e["seeds"] == [spec.evaluation.seed] for e in log)
    for e, row in zip(log, rows):
        assert np.mean(e["success"]) == pytest.approx(float(row["success_rate"]))
        assert np.mean(e["return"]) == pytest.approx(float(row["eval_return"]), abs=1e-3)


def test_ctrl_c_saves_and_resume_finishes(tmp_path):
    """A real `modbot train` process, interrupted with SIGINT after its first checkpoint."""
    exp = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "modbot.cli.main", "train", str(exp), "--out", str(out),
           "--steps", "100000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    latest = out / "checkpoints" / "latest"
    deadline = time.time() + 240
    while not latest.exists() and time.time() < deadline:
        time.sleep(0.5)
    assert latest.exists(), "no checkpoint written"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    state = json.loads((out / "checkpoints" / latest.read_text().strip() / "state.json").read_text())
    assert state["step"] > 0
    done = subprocess.run(cmd[:-1] + [str(state["step"] + 200), "--resume", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["steps"] == state["step"] + 200


def test_split_sac_is_one_linear_head_in_cluster_order():
    """The split heads' rows stacked in cluster order are one linear layer: a plain SAC agent
    holding them acts the same (deterministic and sampled), and their update is the plain
    agent's (SB3's own split-head SAC is held to it in tests/test_stacked_sac.py)."""
    split = SacLearner("split", 46, 8, {"buffer_size": 1000}, seed=0, head_sizes=[4, 4])
    plain = SacLearner("all", 46, 8, {"buffer_size": 1000}, seed=1)
    assert len(split.model.actor.mu.heads) == 2
    merged = {}
    for k, v in split.model.networks.state_dict().items():
        for head in ("mu", "log_std"):
            if k.startswith(f"actor.{head}.heads.0."):
                end = k.rsplit(".", 1)[1]
                merged[f"actor.{head}.{end}"] = th.cat(
                    [v, split.model.networks.state_dict()[f"actor.{head}.heads.1.{end}"]])
        if ".heads." not in k:
            merged[k] = v
    plain.model.load_networks(merged, "merged")
    plain.weights_changed()
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = rng.normal(size=46).astype(np.float32)
        np.testing.assert_allclose(split.deterministic_action(obs), plain.deterministic_action(obs),
                                   atol=1e-6)
        th.manual_seed(3)
        sampled = split.sample_action(obs)
        th.manual_seed(3)
        np.testing.assert_allclose(sampled, plain.sample_action(obs), atol=1e-6)


def test_split_ppo_log_prob_is_the_sum_of_its_clusters():
    learner = PpoLearner("split", 46, 8, {"n_steps": 64, "batch_size": 64}, seed=0,
                         head_sizes=[4, 4])
    policy = learner.model.policy
    obs = th.randn(16, 46)
    actions = th.rand(16, 8) * 2 - 1
    _, log_prob, _ = policy.evaluate_actions(obs, actions)
    dist = policy.get_distribution(obs).distribution  # torch Normal
    parts = sum(dist.log_prob(actions)[:, s].sum(dim=1) for s in (slice(0, 4), slice(4, 8)))
    th.testing.assert_close(log_prob, parts)
    assert len(policy.action_net.heads) == 2


def test_two_sac_agents_learn_to_reach(tmp_path):
    """Learning is real: two independent SAC agents beat a random policy clearly (by more than
    three standard deviations of its return) within a few minutes on one core."""
    from modbot.envs import make_env
    from modbot.eval.rollout import simulate

    path = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    overrides = {"train": {"steps": 6000, "checkpoint_every": 6000},
                 "evaluation": {"every": 6000, "episodes": 10}}
    trainer, result = _train(path, tmp_path / "run", overrides)
    spec = trainer.spec
    random = simulate(make_env("reach"), "random", episodes=10, seed=spec.evaluation.seed,
                      progress=False)
    learned = result["final_evaluation"]["mean_return"]
    assert learned > random["mean_return"] + 3 * random["std_return"], (learned, random)
    with (tmp_path / "run" / "metrics.csv").open() as f:
        first = float(next(csv.DictReader(f))["eval_return"])
    assert learned > first + 20  # and it improved on the untrained policy


def test_target_q_clamp_switch_reproduces_the_original_defect():
    """A target critic predicting 500 with reward 0: the bootstrapped target is γ·500 free, and
    γ·100 clamped (minus the entropy term, ~1); the critics start near 0, so the critic loss
    0.5 · Σ over both critics of mean (q − y)² tells which target the update used."""
    hp = {"buffer_size": 100, "batch_size": 16, "learning_starts": 0, "gamma": 0.99}
    losses = {}
    for name, extra in (("free", {}), ("clamped", {"target_q_clamp": 100.0})):
        learner = SacLearner("a", 4, 2, {**hp, **extra}, seed=0)
        with th.no_grad():
            for q_net in learner.model.critic_target.q_networks:
                q_net[-1].bias.fill_(500.0)
        for _ in range(20):
            learner.store(np.zeros(4), np.zeros(2), 0.0, np.zeros(4), False, False)
        assert learner.after_step(20, np.zeros(4), False)
        losses[name] = learner.losses["critic_loss"]
    assert 0.8 * (0.99 * 500) ** 2 < losses["free"] < 1.2 * (0.99 * 500) ** 2
    assert 0.8 * (0.99 * 100) ** 2 < losses["clamped"] < 1.2 * (0.99 * 100) ** 2


def test_joint_action_critic_sees_the_other_agents_actions(tmp_path):
    path = SCENARIOS_DIR / "experiments" / "two-sac-joint-critic.yaml"
    trainer, _ = _train(path, tmp_path / "run")
    a_slot, b_slot = trainer.system.slots
    model = a_slot.learner.model
    critic_in = model.critic.qf0[0].in_features
    actor_in = model.actor.latent_pi[0].in_features
    assert actor_in == 46 and critic_in == 46 + 4 + 4  # obs + B's 4 actions, + its own 4
    # The stored critic input ends with the action B executed at that step.
    buffer = model.replay_buffer
    np.testing.assert_allclose(buffer.observations[:600, 0, 46:],
                               b_slot.learner.model.replay_buffer.actions[:600, 0], atol=1e-6)
    # The actor ignores that tail: changing it leaves the action unchanged.
    obs = np.random.default_rng(0).normal(size=50).astype(np.float32)
    other = obs.copy()
    other[46:] = 5.0
    np.testing.assert_array_equal(a_slot.learner.deterministic_action(obs),
                                  a_slot.learner.deterministic_action(other))
    th.manual_seed(0)
    sampled = a_slot.learner.sample_action(obs)
    th.manual_seed(0)
    np.testing.assert_array_equal(sampled, a_slot.learner.sample_action(other))


def test_joint_action_critic_needs_sac(tmp_path):
    from modbot.agents.partition import build_partition, load_partition_spec
    from modbot.errors import UserError

    path = tmp_path / "p.yaml"
    path.write_text("name: x\nagents:\n  A: {joints: [panda_joint1, panda_joint2, panda_joint3, "
                    "panda_joint4], algorithm: ppo, critic: joint_action}\n  B: {joints: "
                    "[panda_joint5, panda_joint6, panda_joint7, gripper]}\n")
    spec, source = load_partition_spec(str(path))
    with pytest.raises(UserError, match="joint_action needs"):
        build_partition(spec, tuple(f"panda_joint{i}" for i in range(1, 8)) + ("gripper",), source)


def _torch_params(learner):
    """A learner's torch parameters: modbot's SAC networks, or SB3's PPO policy."""
    model = learner.model
    return (model.networks if hasattr(model, "networks") else model.policy).parameters()


@pytest.mark.parametrize("kind", ["sac", "sac_split", "sac_joint_critic", "ppo", "ppo_split"])
def test_numpy_inference_equals_sb3_predict(kind):
    """NumPy actors against SB3's own `predict(deterministic=True)`: PPO's, and for SAC, SB3's
    SAC of the same shape (tests/sb3_reference.py) holding the same weights."""
    from sb3_reference import reference_sac

    from modbot.train.inference import NumpyActor

    if kind.startswith("sac"):
        learner = SacLearner("a", 50 if kind == "sac_joint_critic" else 46, 8,
                             {"buffer_size": 100}, seed=1,
                             head_sizes=[4, 4] if kind == "sac_split" else None,
                             actor_obs_dim=46 if kind == "sac_joint_critic" else None)
    else:
        learner = PpoLearner("a", 46, 8, {"n_steps": 64, "batch_size": 64}, seed=1,
                             head_sizes=[4, 4] if kind == "ppo_split" else None)
    with th.no_grad():  # move the weights away from their initialization
        for p in _torch_params(learner):
            p.add_(0.3 * th.randn_like(p))
    fast = NumpyActor(learner.model)
    reference = learner.model
    if kind.startswith("sac"):
        m = learner.model
        reference = reference_sac(m.obs_dim, m.act_dim, {"buffer_size": 100}, 0,
                                  head_sizes=m.head_sizes, actor_obs_dim=m.actor_obs_dim)
        reference.policy.load_state_dict(m.networks.state_dict())
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = rng.normal(size=reference.observation_space.shape).astype(np.float32)
        expected, _ = reference.predict(obs, deterministic=True)
        np.testing.assert_allclose(fast(obs), expected, atol=1e-5)


@pytest.mark.parametrize("experiment", ["paper/two-sac", "three-sac", "per-joint-sac",
                                        "paper/sac-ppo", "two-sac-joint-critic"])
def test_batched_actors_equal_each_agent_alone(experiment):
    """All agents' actors in one batch give each agent's own action (or are not batched)."""
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.system import build_system

    spec, _ = load_experiment_spec(experiment)
    system = build_system(spec)
    with th.no_grad():  # distinct weights per agent, away from their initialization
        for slot in system.slots:
            for p in _torch_params(slot.learner):
                p.add_(0.3 * th.randn_like(p))
            slot.learner._fast = None
    batched = system.batched_actors()
    kinds = {type(s.learner).__name__ for s in system.slots}
    assert (batched is None) == (len(kinds) > 1)  # SAC and PPO actors differ: not batched
    rng = np.random.default_rng(0)
    for _ in range(10):
        norm = rng.normal(size=system.env.observation_space.shape).astype(np.float32)
        previous = rng.uniform(-1, 1, len(system.partition.action_names))
        alone = np.concatenate([
            s.learner.deterministic_action(system.with_actions(s, s.view(norm, previous), None))
            for s in system.slots])
        if batched is not None:
            np.testing.assert_allclose(batched(norm, previous), alone, atol=2e-5)
        system.previous_action = previous
        action = system.joint_action(list(np.split(alone, np.cumsum(
            [len(s.action_indices) for s in system.slots])[:-1])))
        np.testing.assert_allclose(action[system._slot_action_indices], alone)


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler: modbot uses the NumPy actors here")
@pytest.mark.parametrize("experiment", ["paper/two-sac", "three-sac", "per-joint-sac",
                                        "paper/sac-ppo", "two-sac-joint-critic", "paper/split-sac",
                                        "paper/centralized-sac", "paper/centralized-ppo"])
def test_compiled_actors_equal_the_numpy_path(experiment):
    """Normalizer + every actor + joint action in one compiled call = the NumPy path, also after
    the weights and the normalizer's statistics change (its cache must follow them)."""
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.system import build_system

    spec, _ = load_experiment_spec(experiment)
    system = build_system(spec)
    rng = np.random.default_rng(0)
    n_obs = system.env.observation_space.shape[0]

    def numpy_path(raw, previous):
        norm = system.normalizer(raw)
        parts = system.deterministic_parts([s.view(norm, previous) for s in system.slots])
        return system.joint_action(parts)

    for change in range(3):
        with th.no_grad():  # distinct weights per agent, away from their initialization
            for slot in system.slots:
                for p in _torch_params(slot.learner):
                    p.add_(0.3 * th.randn_like(p))
                slot.learner._fast = None
        for _ in range(50):
            system.normalizer.update(rng.normal(0.5, 2.0, n_obs))
        compiled = system.compiled_actors()
        assert compiled is not None
        for _ in range(10):
            raw = rng.normal(0.5, 12.0, n_obs)  # many values beyond the ±5 clip
            previous = rng.uniform(-1, 1, len(system.partition.action_names))
            expected = numpy_path(raw, previous)
            system.previous_action = previous
            action = system.act_deterministic(raw, 0)
            assert action.dtype == np.float64 and action.shape == expected.shape
            np.testing.assert_allclose(action, expected, atol=1e-4)  # float32 vs float64 layers
            assert system.previous_action is action


def test_meta_agent_is_not_compiled():
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.system import build_system

    system = build_system(load_experiment_spec("paper/meta-ppo-two-sac")[0])
    assert system.compiled_actors() is None


def test_resume_continues_the_recorded_run_even_if_its_scenario_files_changed(tmp_path):
    """--resume rebuilds the run from its config.yaml, not from the files as they read now."""
    partition = tmp_path / "mine.yaml"
    partition.write_text((SCENARIOS_DIR / "partitions" / "two-sac.yaml").read_text())
    exp = tmp_path / "exp.yaml"
    exp.write_text(f"name: resumable\nenv: reach\npartition: {partition}\n"
                   "train: {steps: 300, checkpoint_every: 300}\n"
                   "evaluation: {every: 300, episodes: 1}\nseed: 0\n")
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "modbot.cli.main", "train", str(exp), "--out", str(out), "--json"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    partition.write_text("name: broken\nagents: {A: {joints: [no_such_joint]}}\n")
    again = subprocess.run(cmd + ["--steps", "600", "--resume"], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["steps"] == 600
    fresh = subprocess.run(cmd + ["--out", str(tmp_path / "other")], capture_output=True,
                           text=True, timeout=300)
    assert fresh.returncode != 0 and "no_such_joint" in fresh.stderr  # a new run reads the file
    assert f"{exp}: key 'partition'" in fresh.stderr


@pytest.mark.parametrize("updates", ["separate", "stacked"])
def test_an_interrupted_and_resumed_run_equals_the_uninterrupted_one(tmp_path, updates):
    """Weights, optimizer states, replay buffers and random-number generators all come back, so
    that stopping at a checkpoint and resuming changes nothing (the checkpoint falls on an
    episode boundary: 200 steps of 40-step episodes), with SB3's updates and with the stacked
    one (its flat Adam moments, its lazily copied weights)."""
    path = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    overrides = {"train": {"steps": 400, "checkpoint_every": 200, "sac_updates": updates},
                 "evaluation": {"every": 100, "episodes": 2}}
    spec, _ = load_experiment_spec(str(path), overrides)
    Trainer(spec, tmp_path / "straight", progress=False).train(400)
    first, _ = load_experiment_spec(str(path), {**overrides, "train": {
        "steps": 200, "checkpoint_every": 200, "sac_updates": updates}})
    Trainer(first, tmp_path / "resumed", progress=False).train(200)
    Trainer(spec, tmp_path / "resumed", resume=True, progress=False).train(400)

    def rows(run):
        with (run / "metrics.csv").open() as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    assert rows(tmp_path / "straight") == rows(tmp_path / "resumed")
    for agent in ("A", "B"):  # every weight, temperature and moment, bit for bit
        files = [np.load(tmp_path / run / "checkpoints" / "step_0000000400" / f"{agent}.sac.npz")
                 for run in ("straight", "resumed")]
        assert files[0].files == files[1].files
        for k in files[0].files:
            assert np.array_equal(files[0][k], files[1][k]), (agent, k)


class InterruptAt(gym.Wrapper):
    """A real env that sends this process SIGINT, as Ctrl-C would, during its n-th step."""

    def __init__(self, env, at: int):
        super().__init__(env)
        self.at, self.steps = at, 0

    def step(self, action):
        self.steps += 1
        if self.steps == self.at:
            os.kill(os.getpid(), signal.SIGINT)
        return self.env.step(action)


def _rows(run):
    with (run / "metrics.csv").open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _same_weights(a: Trainer, b: Trainer) -> None:
    for la, lb in zip(a.system.learners, b.system.learners):
        ma, mb = la.model, lb.model
        sa = (ma.networks if hasattr(ma, "networks") else ma.policy).state_dict()
        sb = (mb.networks if hasattr(mb, "networks") else mb.policy).state_dict()
        for (k, va), vb in zip(sa.items(), sb.values()):
            assert th.equal(va, vb), (la.name, k)


def test_ctrl_c_mid_episode_stops_at_its_end_and_the_resumed_run_equals_the_uninterrupted_one(
        tmp_path):
    """SIGINT in the middle of an episode: training goes on to the episode's end (40-step
    episodes: step 130 → 160), saves there, and the resumed run equals the uninterrupted one."""
    path = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    overrides = {"train": {"steps": 400, "checkpoint_every": 400},
                 "evaluation": {"every": 100, "episodes": 2}}
    spec, _ = load_experiment_spec(str(path), overrides)
    straight = Trainer(spec, tmp_path / "straight", progress=False)
    straight.train(400)
    first = Trainer(spec, tmp_path / "resumed", progress=False)
    first.train_env = InterruptAt(first.train_env, 130)
    with pytest.raises(TrainingInterrupted) as stop:
        first.train(400)
    assert stop.value.step == 160
    assert (tmp_path / "resumed" / "checkpoints" / "latest").read_text().strip() == \
        "step_0000000160"
    resumed = Trainer(spec, tmp_path / "resumed", resume=True, progress=False)
    resumed.train(400)
    assert _rows(tmp_path / "straight") == _rows(tmp_path / "resumed")
    _same_weights(straight, resumed)


def test_a_checkpoint_between_ppo_updates_keeps_the_rollout(tmp_path):
    """sac-ppo on 100-step episodes: the checkpoint at step 300 falls inside PPO's 600-step
    rollout, which it saves, so the resumed run's PPO update at step 600 is the uninterrupted one."""
    path = SCENARIOS_DIR / "experiments" / "grasp" / "paper" / "sac-ppo.yaml"
    overrides = {"train": {"steps": 900, "checkpoint_every": 300},
                 "evaluation": {"every": 300, "episodes": 1}}
    spec, _ = load_experiment_spec(str(path), overrides)
    straight = Trainer(spec, tmp_path / "straight", progress=False)
    straight.train(900)
    first, _ = load_experiment_spec(str(path), {**overrides, "train": {"steps": 300,
                                                                        "checkpoint_every": 300}})
    Trainer(first, tmp_path / "resumed", progress=False).train(300)
    assert (tmp_path / "resumed" / "checkpoints" / "step_0000000300" / "B.rollout.npz").is_file()
    resumed = Trainer(spec, tmp_path / "resumed", resume=True, progress=False)
    assert resumed.system.learners[1].model.rollout_buffer.pos == 300
    resumed.train(900)
    assert _rows(tmp_path / "straight") == _rows(tmp_path / "resumed")
    assert "B/value_loss" in _rows(tmp_path / "straight")[-1]  # PPO did update after the resume
    _same_weights(straight, resumed)


def test_periodic_checkpoints_wait_for_the_episode_to_end(tmp_path):
    """checkpoint_every: 50 on 40-step episodes: checkpoints at the first episode ends at or
    after 50, 100, 150 … (80, 120, 160, 200), where a resumed run continues exactly."""
    path = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    spec, _ = load_experiment_spec(str(path), {
        "train": {"steps": 200, "checkpoint_every": 50, "keep_checkpoints": 10},
        "evaluation": {"every": 200, "episodes": 1}})
    Trainer(spec, tmp_path / "run", progress=False).train(200)
    saved = sorted(p.name for p in (tmp_path / "run" / "checkpoints").glob("step_*"))
    assert saved == [f"step_{s:010d}" for s in (80, 120, 160, 200)]


def test_run_figures_read_a_curve_as_the_benchmarks_define_it(tmp_path):
    """Hand-written evaluations: 80 % is reached at the first of two consecutive evaluations
    ≥ 80 % (a single 90 % before a dip does not count), "held" looks from there on, and the
    stricter lowest-after-the-first-single-80 % looks from the 90 %."""
    from modbot.train.runs import run_figures

    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"experiment": {
        "name": "hand", "seed": 7, "evaluation": {"episodes": 50}}}))
    curve = [(0, 0.0, 0.0), (5000, 0.9, 0.5), (10000, 0.3, 0.9), (15000, 0.82, 0.92),
             (20000, 0.96, 0.6), (25000, 0.8, 1.0)]
    with (tmp_path / "metrics.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "success_rate", "success_ci_low", "success_ci_high", "eval_return",
                    "wall_s", "success_rate_current_actor", "eval_return_current_actor"])
        for step, average, current in curve:
            w.writerow([step, average, 0.1, 0.99, 10.0, step / 100, current, 11.0])
    f = run_figures(tmp_path)
    assert (f["first_success_step"], f["steps_to_80"], f["wall_s_to_80"]) == (5000, 15000, 150.0)
    assert f["held_80"] is True and f["min_after_80"] == 0.8
    assert f["min_after_first_80"] == 0.3
    assert (f["final_success"], f["best_success"], f["steps"]) == (0.8, 0.96, 25000)
    c = run_figures(tmp_path, column="success_rate_current_actor")
    assert (c["steps_to_80"], c["held_80"], c["min_after_80"]) == (10000, False, 0.6)
    assert c["final_return"] == 11.0 and c["final_ci95"][0] < 1.0 < c["final_ci95"][1] + 1e-9


def test_a_run_folder_is_written_by_one_process_at_a_time(tmp_path):
    """A second Trainer on a folder another one holds (a `modbot train --resume` on a run a
    study is training) is refused, naming the folder and the holder; it may go on once the
    first one's train() has ended. Across processes too: a CLI call gets a clean error."""
    from modbot.errors import UserError

    path = SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"
    spec, _ = load_experiment_spec(str(path), {"train": {"steps": 80, "checkpoint_every": 40},
                                               "evaluation": {"every": 80, "episodes": 1}})
    run = tmp_path / "run"
    first = Trainer(spec, run, progress=False)
    with pytest.raises(UserError, match=f"{run} is in use by pid {os.getpid()}"):
        Trainer(spec, run, resume=True, progress=False)
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from modbot.files import "
        f"hold_folder; h = hold_folder(Path({str(tmp_path / 'other')!r}), 'x'); "
        "print('held', flush=True); time.sleep(60)")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        cli = subprocess.run([sys.executable, "-m", "modbot.cli.main", "train", str(path),
                              "--out", str(tmp_path / "other"), "--steps", "40"],
                             capture_output=True, text=True)
        assert cli.returncode == 2 and "Traceback" not in cli.stderr
        assert f"{tmp_path / 'other'} is in use by pid {holder.pid}" in cli.stderr
    finally:
        holder.kill()
        holder.wait()
    first.train(80)
    resumed = Trainer(spec, run, resume=True, progress=False)  # the first one has ended
    assert resumed.step == 80
