"""The SB3 private API modbot's PPO adapter relies on (modbot/train/sb3_private.py) still behaves
as modbot assumes: these fail when an SB3 release changes it, before a training run silently goes
wrong. (modbot's SAC is its own and uses none of SB3: tests/test_sac_model.py.)"""

from __future__ import annotations

import gymnasium as gym
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

from modbot.train.sb3_private import set_progress, set_update_count, update_count


@pytest.fixture
def ppo():
    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=2,
                policy_kwargs={"net_arch": [8]}, seed=0, device="cpu",
                learning_rate=lambda progress_remaining: 1e-3 * progress_remaining)
    model.set_logger(configure(None, []))  # silent
    return model, env


def test_progress_drives_the_learning_rate_schedule(ppo):
    model, _ = ppo
    set_progress(model, 250, 1000)
    assert model.num_timesteps == 250
    assert model._current_progress_remaining == pytest.approx(0.75)
    model._update_learning_rate(model.policy.optimizer)  # SB3 applies the schedule in train()
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.75e-3)


def test_update_count_is_what_train_advances(ppo):
    model, env = ppo
    model.learn(32)  # one rollout, one train() of n_epochs
    before = update_count(model)
    assert before == 2
    model.train()
    assert update_count(model) == before + 2
    set_update_count(model, 7)
    assert update_count(model) == 7
