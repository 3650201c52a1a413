"""The SB3 private API modbot relies on (modbot/train/sb3_private.py) still behaves as modbot
assumes: these fail when an SB3 release changes it, before a training run silently goes wrong."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from modbot.train.sb3_private import (clamp_target_critic, set_progress, set_update_count,
                                      update_count)


@pytest.fixture
def sac():
    env = gym.make("Pendulum-v1")
    model = SAC("MlpPolicy", env, learning_starts=0, batch_size=8, buffer_size=100,
                policy_kwargs={"net_arch": [8]}, seed=0, device="cpu",
                learning_rate=lambda progress_remaining: 1e-3 * progress_remaining)
    model.set_logger(configure(None, []))  # silent
    return model, env


def test_progress_drives_the_learning_rate_schedule(sac):
    model, _ = sac
    set_progress(model, 250, 1000)
    assert model.num_timesteps == 250
    assert model._current_progress_remaining == pytest.approx(0.75)
    model._update_learning_rate(model.actor.optimizer)  # SB3 applies the schedule in train()
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(0.75e-3)


def test_update_count_is_what_train_advances(sac):
    model, env = sac
    model.learn(20)  # fills the buffer and takes gradient steps
    before = update_count(model)
    model.train(gradient_steps=3, batch_size=8)
    assert update_count(model) == before + 3
    set_update_count(model, 7)
    assert update_count(model) == 7


def test_clamped_target_critic_bounds_what_the_sac_target_uses(sac):
    model, _ = sac
    obs = th.randn(5, 3)
    actions = th.rand(5, 1) * 2 - 1
    with th.no_grad():
        for p in model.critic_target.parameters():
            p.fill_(3.0)  # large Q values
        unclamped = model.critic_target(obs, actions)
        clamp_target_critic(model, 1.5)
        clamped = model.critic_target(obs, actions)
    assert isinstance(unclamped, tuple) and len(clamped) == len(unclamped) == 2
    assert all(q.shape == (5, 1) for q in clamped)
    assert max(float(q.abs().max()) for q in unclamped) > 1.5
    assert all(float(q.abs().max()) <= 1.5 for q in clamped)
    np.testing.assert_allclose(clamped[0].numpy(), np.clip(unclamped[0].numpy(), -1.5, 1.5))
