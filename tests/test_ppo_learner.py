"""modbot drives SB3's PPO by hand (act, store, after_step: modbot/train/learners.py), so that
several agents can share one env step. Driven that way on a real modbot env it must learn what
SB3's own `PPO.learn()` learns on the same env from the same seed: same rollouts (time-limit
bootstrap, episode starts, the last value), same updates."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from modbot.envs import make_env
from modbot.spec.env import load_env_spec
from modbot.train.learners import PpoLearner

# Three updates of 50-step rollouts over 20-step episodes: rollouts end mid-episode and
# episodes end (by the time limit) inside rollouts.
HP = dict(learning_rate=3e-4, n_steps=50, batch_size=25, n_epochs=2, gamma=0.99,
          gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, max_grad_norm=0.5)
STEPS, SEED = 150, 3


def _env():
    return make_env(load_env_spec("reach", {"timing": {"episode_steps": 20}}))


def _by_hand() -> dict[str, th.Tensor]:
    env = _env()
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    learner = PpoLearner("A", n_obs, n_act, {"net_arch": [32, 32], **HP}, SEED)
    obs, _ = env.reset(seed=SEED)
    for step in range(STEPS):
        learner.set_progress(step, STEPS)
        action = learner.act(obs.astype(np.float32), step)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        learner.store(obs.astype(np.float32), action, reward, next_obs.astype(np.float32),
                      terminated, truncated)
        learner.after_step(step + 1, next_obs.astype(np.float32), terminated or truncated)
        obs = env.reset()[0] if terminated or truncated else next_obs
    return {k: v.clone() for k, v in learner.model.policy.state_dict().items()}


def _sb3_learn() -> dict[str, th.Tensor]:
    model = PPO("MlpPolicy", _env(), policy_kwargs={"net_arch": dict(pi=[32, 32], vf=[32, 32])},
                seed=SEED, device="cpu", **HP)
    model.learn(STEPS)
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def test_ppo_driven_by_hand_learns_what_sb3_learn_does():
    mine, theirs = _by_hand(), _sb3_learn()
    assert mine.keys() == theirs.keys()
    untrained = {k: v.clone() for k, v in PPO(
        "MlpPolicy", _env(), policy_kwargs={"net_arch": dict(pi=[32, 32], vf=[32, 32])},
        seed=SEED, device="cpu", **HP).policy.state_dict().items()}
    moved = max(float((theirs[k] - untrained[k]).abs().max()) for k in theirs)
    assert moved > 1e-3  # the updates did change the weights
    for k in theirs:
        # float32 rounding of the bootstrapped reward may differ (SB3 adds in float32).
        assert mine[k] == pytest.approx(theirs[k], rel=1e-4, abs=1e-6), k
