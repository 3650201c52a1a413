"""Training stage: modbot's SAC policy: SB3's `SACPolicy`, optionally with LayerNorm in the
critics (`critic_layer_norm`, a learning switch of the `learn` preset, docs/training.md).

With LayerNorm each hidden layer of each Q-network is Linear → LayerNorm → activation (as in
RLPD and DroQ). It bounds the critic's features, which keeps the Q-estimates from running away
when a few high-reward transitions (a lift, demonstrations) dominate the targets. Off, the policy
is exactly SB3's (same modules, same parameter names, same initialization).
"""

from __future__ import annotations

from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.sac.policies import SACPolicy
from torch import nn


def layer_norm_mlp(in_features: int, net_arch: list[int], activation: type[nn.Module]
                   ) -> nn.Sequential:
    """Linear → LayerNorm → activation per hidden layer, then a linear output of size 1."""
    layers: list[nn.Module] = []
    last = in_features
    for width in net_arch:
        layers += [nn.Linear(last, width), nn.LayerNorm(width), activation()]
        last = width
    layers.append(nn.Linear(last, 1))
    return nn.Sequential(*layers)


class ModbotSACPolicy(SACPolicy):
    """`SACPolicy` with the `critic_layer_norm` switch (off: SB3's policy unchanged)."""

    def __init__(self, *args, critic_layer_norm: bool = False, **kwargs):
        self.critic_layer_norm = bool(critic_layer_norm)
        super().__init__(*args, **kwargs)

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        if self.critic_layer_norm:
            first = critic.q_networks[0][0]
            for i in range(critic.n_critics):
                q_net = layer_norm_mlp(first.in_features, self.critic_kwargs["net_arch"],
                                       self.critic_kwargs["activation_fn"]).to(self.device)
                critic.add_module(f"qf{i}", q_net)  # replaces SB3's module of the same name
                critic.q_networks[i] = q_net
        return critic

    def _get_constructor_parameters(self):
        return {**super()._get_constructor_parameters(),
                "critic_layer_norm": self.critic_layer_norm}
