"""The learning switches of the learnable grasp-and-lift (docs/training.md), on real MuJoCo,
Pinocchio and SB3: SAC buffers store raw observations and normalize them when sampled (the
stale-normalization fix), demonstrations land in each agent's buffer with its own slice,
LayerNorm critics, `all_agents` settings, and `train.stop_when`."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml

from modbot.envs import make_env
from modbot.errors import UserError
from modbot.expert.scripted import ScriptedExpert
from modbot.spec.experiment import load_experiment_spec
from modbot.train.learners import SacLearner
from modbot.train.trainer import Trainer


class RecordObservations(gym.Wrapper):
    """A real env that also keeps the (raw, float64) observation each step acted on."""

    def __init__(self, env):
        super().__init__(env)
        self.seen: list[np.ndarray] = []
        self._current = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._current = obs.copy()
        return obs, info

    def step(self, action):
        self.seen.append(self._current)
        out = self.env.step(action)
        self._current = out[0].copy()
        return out


def _experiment(tmp_path, partition: str, extra: str = "") -> str:
    path = tmp_path / "exp.yaml"
    path.write_text(f"name: t\nenv: learn\npartition: {partition}\nall_agents: {{preset: learn}}\n"
                    f"train: {{steps: 300, checkpoint_every: 300}}\n"
                    f"evaluation: {{every: 300, episodes: 1}}\n{extra}")
    return str(path)


def _nearest(rows: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """For each row, the distance to the closest expected row."""
    d = np.abs(rows[:, None, :] - expected[None, :, :]).max(axis=2)
    return d.min(axis=1)


@pytest.mark.parametrize("partition",
                         ["two-sac", "three-sac", "split-sac", "two-sac-joint-critic"])
def test_sac_buffers_store_raw_views_and_normalize_when_sampled(tmp_path, partition):
    """Fails on the old behaviour (views normalized with the statistics of the moment they were
    stored): a stored row must be the raw view, and a sampled batch must be that raw view
    normalized with the statistics *now*, also after the statistics have moved on."""
    spec, _ = load_experiment_spec(_experiment(tmp_path, partition))
    trainer = Trainer(spec, tmp_path / "run", progress=False)
    env = RecordObservations(trainer.system.env)
    trainer.train_env = env
    trainer.train(300)
    system = trainer.system
    raw = np.array(env.seen[:300])  # the observation before each of the 300 stored steps
    for slot in system.slots:
        buffer = slot.learner.model.replay_buffer
        k = len(slot.view.indices)
        stored = buffer.observations[:300, 0, :k]
        np.testing.assert_allclose(stored, raw[:, slot.view.indices].astype(np.float32))
        for moved in range(2):  # now, and after the statistics moved
            norm = system.normalizer
            expected = np.clip((raw[:, slot.view.indices] - norm.mean[slot.view.indices])
                               / norm.std[slot.view.indices], -norm.clip, norm.clip)
            update = slot.learner.own_update()
            batch = update.sample(update.batch_size)[0][0].numpy()  # what the update reads
            assert _nearest(batch[:, :k], expected).max() < 1e-4
            # The other agents' previous actions are not normalized.
            tail = buffer.observations[:300, 0, k:]
            if tail.shape[1]:
                assert _nearest(batch[:, k:], tail).max() < 1e-6
            for obs in raw[::7] * 1.5 + 0.1:  # move the running statistics
                norm.update(obs)
    # Old behaviour check: the statistics did move, so a normalized-at-storage row would differ.
    assert np.abs(system.normalizer.mean - raw.mean(axis=0)).max() > 0.01


def test_demonstrations_land_in_each_agents_buffer_with_its_slice(tmp_path):
    extra = "demonstrations: {episodes: 2, action_noise: 0.0, batch_share: 0.25, seed: 77}\n"
    spec, _ = load_experiment_spec(_experiment(tmp_path, "three-sac", extra), {"seed": 3})
    trainer = Trainer(spec, tmp_path / "run", progress=False)
    trainer.train(300)
    system = trainer.system
    # The expected transitions, from a fresh env and expert (noise 0: no randomness).
    env = make_env("learn")
    expert = ScriptedExpert(env)
    obs_rows, act_rows, prev_rows, term_rows = [], [], [], []
    for episode in range(2):
        obs, _ = env.reset(seed=77 + 10_000 * 3 + episode)
        expert.reset()
        previous = np.zeros(8)
        while True:
            action = expert.act(obs)
            obs_rows.append(obs)
            prev_rows.append(previous)
            act_rows.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            term_rows.append(info["reward_terms"])
            previous = action
            if terminated or truncated:
                break
    obs_rows, act_rows, prev_rows = map(np.array, (obs_rows, act_rows, prev_rows))
    assert len(obs_rows) == 200
    clusters = {"shoulder": [0, 1], "elbow": [2, 3], "wrist": [4, 5, 6, 7]}
    for slot in system.slots:
        name = slot.learner.name
        buffer = slot.learner.model.replay_buffer
        demo = buffer.demonstrations
        assert demo.size() == 200 and buffer.demo_share == 0.25
        np.testing.assert_allclose(demo.actions[:, 0], act_rows[:, clusters[name]], atol=1e-6)
        k = len(slot.view.indices)
        np.testing.assert_allclose(demo.observations[:, 0, :k],
                                   obs_rows[:, slot.view.indices], rtol=1e-6, atol=1e-6)
        others = [i for i in range(8) if i not in clusters[name]]
        np.testing.assert_allclose(demo.observations[:, 0, k:], prev_rows[:, others], atol=1e-6)
        weights = {"lift_grip": 2.0, "grasp": 2.0} if name == "wrist" else {}
        rewards = [sum(v * weights.get(t, 1.0) for t, v in terms.items()) for terms in term_rows]
        np.testing.assert_allclose(demo.rewards[:, 0], rewards, rtol=1e-5)
        # A quarter of every batch comes from them.
        assert buffer.demo_count(256) == 64
    summary = json.loads((tmp_path / "run" / "demonstrations.json").read_text())
    assert summary["episodes"] == 2 and summary["transitions"] == 200


def test_demonstrations_refuse_ppo(tmp_path):
    extra = "demonstrations: {episodes: 1}\n"
    path = _experiment(tmp_path, "sac-ppo", extra).replace("all_agents: {preset: learn}\n", "")
    spec, _ = load_experiment_spec(path, {"all_agents": {"preset": None}})
    with pytest.raises(UserError, match="PPO learner or a meta-agent"):
        Trainer(spec, tmp_path / "run", progress=False)


def test_layer_norm_critics_and_sb3_critics_otherwise():
    plain = SacLearner("a", 46, 4, {"buffer_size": 100}, seed=0)
    normed = SacLearner("a", 46, 4, {"buffer_size": 100, "critic_layer_norm": True}, seed=0)
    for net in normed.model.critic.q_networks + normed.model.critic_target.q_networks:
        kinds = [type(m).__name__ for m in net]
        assert kinds == ["Linear", "LayerNorm", "ReLU", "Linear", "LayerNorm", "ReLU", "Linear"]
    assert not any(isinstance(m, th.nn.LayerNorm) for m in plain.model.critic.modules())
    # Off, the parameters are SB3's own MlpPolicy's, name for name and value for value.
    from stable_baselines3 import SAC

    from modbot.train.learners import SpacesOnly

    sb3 = SAC("MlpPolicy", SpacesOnly(46, 4), policy_kwargs={"net_arch": [64, 64]}, seed=0,
              device="cpu", buffer_size=100)
    ours, theirs = plain.model.networks.state_dict(), sb3.policy.state_dict()
    assert list(ours) == list(theirs)
    for k in ours:
        assert th.equal(ours[k], theirs[k]), k
    # Every critic parameter (LayerNorm's too) is trained by the critic update: one step moves
    # each of them (the critic's flat Adam holds every one).
    update = normed.own_update()
    assert update.critic.flat.numel() == sum(p.numel() for p in normed.model.critic.parameters())
    rng = np.random.default_rng(0)
    for _ in range(300):
        normed.store(rng.normal(size=46), rng.uniform(-1, 1, 4), float(rng.normal()),
                     rng.normal(size=46), False, False)
    before = {k: v.clone() for k, v in normed.model.critic.state_dict().items()}
    normed.own_update().train(1)
    for k, v in normed.model.critic.state_dict().items():
        assert not th.equal(v, before[k]), k


def test_all_agents_gives_every_agent_the_same_settings(tmp_path):
    spec, _ = load_experiment_spec(_experiment(tmp_path, "three-sac"),
                                   {"all_agents": {"hyperparameters": {"batch_size": 64}}})
    trainer = Trainer(spec, tmp_path / "run", progress=False)
    models = [s.learner.model for s in trainer.system.slots]
    assert {m.settings.batch_size for m in models} == {64}
    assert all(m.settings.critic_layer_norm for m in models)  # the learn preset's
    recorded = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["partition"]
    assert {a["preset"] for a in recorded["agents"].values()} == {"learn"}


def test_stop_when_ends_training_after_consecutive_successes(tmp_path):
    """A reach task whose tolerance every episode meets: training stops after 2 evaluations."""
    path = tmp_path / "exp.yaml"
    path.write_text("name: stop\nenv: reach\npartition: reach-two-sac\n"
                    "env_overrides: {success: {reach_tolerance: 10.0}}\n"
                    "train: {steps: 5000, checkpoint_every: 5000, "
                    "stop_when: {success_rate: 1.0, consecutive: 2}}\n"
                    "evaluation: {every: 200, episodes: 2}\n")
    spec, _ = load_experiment_spec(str(path))
    result = Trainer(spec, tmp_path / "run", progress=False).train(5000)
    assert result["stopped_early"] and result["steps"] == 200
    with (tmp_path / "run" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [0, 200]
    assert all(float(r["wall_s"]) >= 0 for r in rows)
    # A resumed run that already stopped does not train on.
    resumed = Trainer(spec, tmp_path / "run", resume=True, progress=False).train(5000)
    assert resumed["steps"] == 200


def test_demonstrations_raise_two_sac_return_over_seeds_within_a_test_budget(tmp_path):
    """A real learning signal that can fail, with a margin that holds across seeds and CPUs: two
    SAC agents on the learn preset, 5 K steps, seeds 0 and 1, with and without demonstrations
    (four `modbot train` processes). The mean evaluation return over the two seeds with
    demonstrations must be more than twice the mean without.

    Why this margin holds: in the reproduction study (docs/results/studies/reproduce-learn,
    curves.csv, 5 seeds each, 50 episodes) the evaluation return at 5 K steps was 10-44 with
    demonstrations and 2.8-4.2 without; the worst pair of seeds gives a ratio of 3.0, the median
    pair about 6. A single seed's grasp term, which this test asserted before, flipped between
    CPUs (float kernels differ and learning is chaotic)."""
    import subprocess
    import sys

    demos = "demonstrations: {episodes: 40, action_noise: 0.1, batch_share: 0.5}\n"
    runs = {}
    for name, extra in (("with", demos), ("without", "")):
        path = tmp_path / f"{name}.yaml"
        path.write_text(f"name: {name}\nenv: learn\npartition: two-sac\n"
                        "all_agents: {preset: learn}\n"
                        "train: {steps: 5000, checkpoint_every: 5000, sac_updates: stacked}\n"
                        f"evaluation: {{every: 5000, episodes: 20}}\n{extra}")
        for seed in (0, 1):
            runs[name, seed] = subprocess.Popen(
                [sys.executable, "-m", "modbot.cli.main", "train", str(path), "--seed",
                 str(seed), "--out", str(tmp_path / f"{name}{seed}"), "--json"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    final = {}
    for (name, seed), proc in runs.items():
        out, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
        with (tmp_path / f"{name}{seed}" / "metrics.csv").open() as f:
            final[name, seed] = list(csv.DictReader(f))[-1]
        assert int(final[name, seed]["step"]) == 5000
    mean_return = {name: np.mean([float(final[name, s]["eval_return"]) for s in (0, 1)])
                   for name in ("with", "without")}
    assert mean_return["with"] > 2.0 * mean_return["without"], mean_return
