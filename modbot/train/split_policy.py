"""Training stage: the paper's "decentralized single agent": policies whose action output is
split into one head per cluster (modbot's SAC: `SacActor(head_sizes=...)`; SB3's PPO: the policy
below).

Why this equals the centralized agent (docs/training.md): k linear heads 64 → nᵢ are exactly one
linear layer 64 → Σnᵢ (same function class; PyTorch initializes each row from the same
fan-in-dependent distribution), the diagonal Gaussian's log-probability is a sum over action
dimensions either way, and Adam updates each parameter independently. The split changes only the
bookkeeping, which is what `tests/test_training.py` checks.
"""

from __future__ import annotations

from functools import partial

import numpy as np
from stable_baselines3.common.policies import ActorCriticPolicy

from modbot.train.sac_model import SplitLinear

__all__ = ["SplitHeadActorCriticPolicy", "SplitLinear", "head_slices"]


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


def head_slices(head_sizes: list[int]) -> list[slice]:
    edges = np.cumsum([0, *head_sizes])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
