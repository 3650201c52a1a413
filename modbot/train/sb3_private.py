"""Training stage: every use of Stable-Baselines3's private API, in one place: the PPO adapter's
(modbot/train/learners.py, PpoLearner). modbot's SAC is its own (modbot/train/sac_model.py).

modbot drives SB3's PPO step by step from its own loop (modbot/train/trainer.py) instead of
`model.learn()`, so it needs two things SB3 keeps private. Each is wrapped here and checked by
tests/test_sb3_private.py, which fails when an SB3 release changes one of them; pyproject.toml
pins the range of SB3 versions those tests passed on.

1. `_update_current_progress_remaining(step, total)`: the progress that learning-rate and
   clip-range schedules read (`learn()` calls it every rollout).
2. `_n_updates`: the update counter SB3's `train()` advances and logs; checkpoint loading keeps
   it right.
"""

from __future__ import annotations

from stable_baselines3.common.base_class import BaseAlgorithm


def set_progress(model: BaseAlgorithm, step: int, total: int) -> None:
    """Tell `model` it is at env step `step` of `total` (learning-rate schedules, logging)."""
    model.num_timesteps = step
    model._update_current_progress_remaining(step, max(total, 1))


def update_count(model: BaseAlgorithm) -> int:
    """Gradient steps `model` has taken."""
    return int(model._n_updates)


def set_update_count(model: BaseAlgorithm, count: int) -> None:
    model._n_updates = int(count)
