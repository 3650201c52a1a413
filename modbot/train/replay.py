"""Training stage: the SAC learners' replay buffer. It stores *raw* observation views and
normalizes them when a batch is sampled, with the running statistics of that moment, and can mix
a fixed share of demonstration transitions into every batch.

Why raw: the statistics move while the buffer fills. An observation normalized when it was
stored keeps the mean and std of that moment, so the same state reaches the critic as different
inputs depending on its age (after 1 episode or after 21: +5.0 against 0.0 for one value). The
paper's code, and SB3's own VecNormalize path, store raw observations and normalize at sampling.

PPO's rollouts are different: they are used once, right after collection, with the
log-probabilities computed from the normalized input the policy acted on, so PPO keeps storing
what it acted on (as SB3's VecNormalize does for on-policy algorithms).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples


class ViewNormalization:
    """Normalizes a batch of one agent's raw model inputs: the first `len(indices)` values are
    observation values `obs[indices]` (normalized with the current statistics, as the policy
    sees them when acting); the rest (previous actions, a joint-action critic's other actions)
    pass through unchanged. Duck-typed as SB3's VecNormalize for `ReplayBuffer.sample(env=…)`."""

    def __init__(self, normalizer: Callable[[], object], indices: np.ndarray):
        self.normalizer = normalizer  # returns the system's current ObservationNormalizer
        self.indices = np.asarray(indices, dtype=int)

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        norm = self.normalizer()
        if not norm.enabled:
            return obs
        k = len(self.indices)
        out = np.array(obs, dtype=np.float32)
        x = (obs[:, :k] - norm.mean[self.indices]) / norm.cached_std()[self.indices]
        out[:, :k] = np.clip(x, -norm.clip, norm.clip)
        return out

    @staticmethod
    def normalize_reward(reward: np.ndarray) -> np.ndarray:
        return reward


class ModbotReplayBuffer(ReplayBuffer):
    """SB3's ReplayBuffer (same storage, same uniform sampling) with sampling-time normalization
    (`normalization`) and demonstrations (`demonstrations`, a filled ReplayBuffer of the same
    shapes) making up `demo_share` of every batch."""

    normalization: ViewNormalization | None = None
    demonstrations: ReplayBuffer | None = None
    demo_share: float = 0.0

    def demo_count(self, batch_size: int) -> int:
        if self.demonstrations is None or self.demonstrations.size() == 0:
            return 0
        return int(round(self.demo_share * batch_size))

    def sample(self, batch_size: int, env=None) -> ReplayBufferSamples:
        # SB3's SAC passes its VecNormalize (None here: modbot's runner normalizes).
        transform = self.normalization if env is None else env
        n_demo = self.demo_count(batch_size)
        online = super().sample(batch_size - n_demo, env=transform)
        if n_demo == 0:
            return online
        demo = self.demonstrations.sample(n_demo, env=transform)
        return ReplayBufferSamples(*(None if a is None else th.cat([a, b])
                                     for a, b in zip(online, demo)))
