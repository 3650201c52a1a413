"""Training stage: the paper's "decentralized single agent": SB3 policies whose action output is
split into one head per cluster.

Why this equals the centralized agent (docs/training.md): k linear heads 64 → nᵢ are exactly one
linear layer 64 → Σnᵢ (same function class; PyTorch initializes each row from the same
fan-in-dependent distribution), the diagonal Gaussian's log-probability is a sum over action
dimensions either way, and Adam updates each parameter independently. The split changes only the
bookkeeping, which is what `tests/test_training.py` checks.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import Actor
from torch import nn

from modbot.train.sac_policy import ModbotSACPolicy


class SplitLinear(nn.Module):
    """One `nn.Linear` head per cluster; the outputs are concatenated in cluster order."""

    def __init__(self, in_features: int, head_sizes: list[int]):
        super().__init__()
        self.head_sizes = list(head_sizes)
        self.heads = nn.ModuleList(nn.Linear(in_features, n) for n in head_sizes)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.cat([head(x) for head in self.heads], dim=-1)


class SplitHeadSACPolicy(ModbotSACPolicy):
    """SAC policy whose actor mean and log-std layers are split into per-cluster heads."""

    def __init__(self, *args, head_sizes: list[int], **kwargs):
        self.head_sizes = list(head_sizes)
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor=None) -> Actor:
        actor = super().make_actor(features_extractor)
        if sum(self.head_sizes) != actor.action_space.shape[0]:
            raise ValueError(f"head sizes {self.head_sizes} do not add up to the action size")
        last = actor.mu.in_features
        actor.mu = SplitLinear(last, self.head_sizes).to(self.device)
        actor.log_std = SplitLinear(last, self.head_sizes).to(self.device)
        return actor

    def _get_constructor_parameters(self):
        return {**super()._get_constructor_parameters(), "head_sizes": self.head_sizes}


class SplitHeadActorCriticPolicy(ActorCriticPolicy):
    """PPO policy whose action mean layer is split into per-cluster heads."""

    def __init__(self, *args, head_sizes: list[int], **kwargs):
        self.head_sizes = list(head_sizes)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.action_net = SplitLinear(self.mlp_extractor.latent_dim_pi, self.head_sizes)
        if self.ortho_init:
            self.action_net.apply(partial(self.init_weights, gain=0.01))
        # The parameters changed: rebuild the optimizer as SB3 does at the end of _build.
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1),
                                              **self.optimizer_kwargs)

    def _get_constructor_parameters(self):
        return {**super()._get_constructor_parameters(), "head_sizes": self.head_sizes}


class LeadingSlice(BaseFeaturesExtractor):
    """Features = the first `size` observation values (the actor's part of the input)."""

    def __init__(self, observation_space, size: int):
        super().__init__(observation_space, features_dim=size)
        self.size = size

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return obs[..., : self.size]


class JointActionCriticSACPolicy(ModbotSACPolicy):
    """SAC policy whose critic input is the observation followed by the other agents' actions,
    while the actor sees only the first `actor_obs_dim` values (a centralized critic)."""

    def __init__(self, *args, actor_obs_dim: int, **kwargs):
        self.actor_obs_dim = actor_obs_dim
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor=None) -> Actor:
        extractor = LeadingSlice(self.observation_space, self.actor_obs_dim)
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, extractor)
        return Actor(**actor_kwargs).to(self.device)

    def _get_constructor_parameters(self):
        return {**super()._get_constructor_parameters(), "actor_obs_dim": self.actor_obs_dim}


def head_slices(head_sizes: list[int]) -> list[slice]:
    edges = np.cumsum([0, *head_sizes])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
