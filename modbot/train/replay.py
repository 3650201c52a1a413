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


class ViewNormalization:
    """Normalizes a batch of one agent's raw model inputs: the first `len(indices)` values are
    observation values `obs[indices]` (normalized with the current statistics, as the policy
    sees them when acting); the rest (previous actions, a joint-action critic's other actions)
    pass through unchanged. modbot/train/stacked_sac.py applies it to every agent at once."""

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


class ReplayBuffer:
    """A ring buffer of one agent's transitions, in SB3's layout (arrays [capacity, 1, ·],
    float32, `pos` and `full`), so that the stacked update samples it as SB3 sampled its own
    (tests/test_stacked_sac.py). `normalization` normalizes sampled observations;
    `demonstrations` (a filled buffer of the same shapes) make up `demo_share` of every batch."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        self.buffer_size = max(int(capacity), 1)
        self.observations = np.zeros((self.buffer_size, 1, obs_dim), dtype=np.float32)
        self.next_observations = np.zeros_like(self.observations)
        self.actions = np.zeros((self.buffer_size, 1, act_dim), dtype=np.float32)
        self.rewards = np.zeros((self.buffer_size, 1), dtype=np.float32)
        self.dones = np.zeros((self.buffer_size, 1), dtype=np.float32)
        self.timeouts = np.zeros((self.buffer_size, 1), dtype=np.float32)
        self.pos, self.full = 0, False
        self.normalization: ViewNormalization | None = None
        self.demonstrations: ReplayBuffer | None = None
        self.demo_share = 0.0
        self._addresses: tuple | None = None  # (arrays, their addresses): addresses()

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.observations, self.next_observations, self.actions, self.rewards,
                self.dones, self.timeouts)

    def addresses(self) -> tuple[int, ...]:
        """The data addresses of `arrays()`, for the compiled batch gather
        (modbot/train/stacked_sac.py), looked up once (NumPy's `.ctypes.data` costs about a
        microsecond each) and again where an array was replaced (a loaded checkpoint)."""
        arrays = self.arrays()
        cached = self._addresses
        if cached is None or any(a is not b for a, b in zip(arrays, cached[0])):
            cached = self._addresses = (arrays, tuple(a.ctypes.data for a in arrays))
        return cached[1]

    def size(self) -> int:
        return self.buffer_size if self.full else self.pos

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: float,
            done: bool, timeout: bool) -> None:
        """One transition; `timeout`: the episode was cut by its time limit (not terminated),
        so its target bootstraps."""
        i = self.pos
        self.observations[i, 0] = obs
        self.next_observations[i, 0] = next_obs
        self.actions[i, 0] = action
        self.rewards[i, 0] = reward
        self.dones[i, 0] = done
        self.timeouts[i, 0] = timeout
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full, self.pos = True, 0

    def demo_count(self, batch_size: int) -> int:
        if self.demonstrations is None or self.demonstrations.size() == 0:
            return 0
        return int(round(self.demo_share * batch_size))
