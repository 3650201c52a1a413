"""Training stage: every use of Stable-Baselines3's private API, in one place.

modbot drives SB3's learners step by step from its own loop (modbot/train/trainer.py) instead
of `model.learn()`, so it needs three things SB3 keeps private. Each is wrapped here and checked
by tests/test_sb3_private.py, which fails when an SB3 release changes one of them; pyproject.toml
pins the range of SB3 versions those tests passed on.

1. `_update_current_progress_remaining(step, total)`: the progress that learning-rate schedules
   read (`learn()` calls it every rollout).
2. `_n_updates`: the gradient-step counter SB3's `train()` advances and logs; modbot's stacked
   update (modbot/train/stacked_sac.py) and checkpoint loading keep it right.
3. `critic_target.forward`: patched to clamp bootstrapped Q values (the original code's defect,
   kept as a named switch: `target_q_clamp`).
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.sac import SAC


def set_progress(model: BaseAlgorithm, step: int, total: int) -> None:
    """Tell `model` it is at env step `step` of `total` (learning-rate schedules, logging)."""
    model.num_timesteps = step
    model._update_current_progress_remaining(step, max(total, 1))


def update_count(model: BaseAlgorithm) -> int:
    """Gradient steps `model` has taken."""
    return int(model._n_updates)


def set_update_count(model: BaseAlgorithm, count: int) -> None:
    model._n_updates = int(count)


def clamp_target_critic(model: SAC, bound: float) -> None:
    """Reproduce the original code's defect: bootstrapped Q estimates clamped to ±bound.

    SB3's SAC computes its target from `critic_target(next_obs, next_action)`; clamping those
    outputs bounds the target at r + γ·bound, as the original's clamp did.
    """
    critic_target = model.critic_target
    forward = critic_target.forward

    def clamped(obs, actions):
        return tuple(th.clamp(q, -bound, bound) for q in forward(obs, actions))

    critic_target.forward = clamped
