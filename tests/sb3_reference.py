"""SB3's own SAC in the shapes modbot's SAC takes (LayerNorm critics, split heads, joint-action
critics): the reference the tests hold modbot's SAC to (tests/test_stacked_sac.py,
tests/test_sac_model.py). These are the SB3 policy subclasses modbot trained with before it had
its own SAC, kept here as test code only: nothing in `modbot/` imports them.
"""

from __future__ import annotations

import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from modbot.train.learners import SpacesOnly
from modbot.train.sac_model import SplitLinear


def _layer_norm_mlp(in_features: int, net_arch: list[int], activation) -> nn.Sequential:
    layers: list[nn.Module] = []
    last = in_features
    for width in net_arch:
        layers += [nn.Linear(last, width), nn.LayerNorm(width), activation()]
        last = width
    layers.append(nn.Linear(last, 1))
    return nn.Sequential(*layers)


class _Policy(SACPolicy):
    def __init__(self, *args, critic_layer_norm: bool = False, head_sizes=None,
                 actor_obs_dim=None, **kwargs):
        self.critic_layer_norm, self.head_sizes = critic_layer_norm, head_sizes
        self.actor_obs_dim = actor_obs_dim
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor=None) -> Actor:
        if self.actor_obs_dim is not None:
            extractor = _LeadingSlice(self.observation_space, self.actor_obs_dim)
            kwargs = self._update_features_extractor(self.actor_kwargs, extractor)
            actor = Actor(**kwargs)
        else:
            actor = super().make_actor(features_extractor)
        if self.head_sizes is not None:
            last = actor.mu.in_features
            actor.mu = SplitLinear(last, self.head_sizes)
            actor.log_std = SplitLinear(last, self.head_sizes)
        return actor

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        if self.critic_layer_norm:
            first = critic.q_networks[0][0]
            for i in range(critic.n_critics):
                q_net = _layer_norm_mlp(first.in_features, self.critic_kwargs["net_arch"],
                                        self.critic_kwargs["activation_fn"])
                critic.add_module(f"qf{i}", q_net)
                critic.q_networks[i] = q_net
        return critic


class _LeadingSlice(BaseFeaturesExtractor):
    def __init__(self, observation_space, size: int):
        super().__init__(observation_space, features_dim=size)
        self.size = size

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return obs[..., : self.size]


def reference_sac(obs_dim: int, act_dim: int, hp: dict, seed: int, head_sizes=None,
                  actor_obs_dim=None) -> SAC:
    """SB3's SAC with modbot's hyper-parameters `hp` (modbot's names), silent."""
    hp = dict(hp)
    kwargs = {"net_arch": hp.pop("net_arch", [64, 64]),
              "critic_layer_norm": bool(hp.pop("critic_layer_norm", False)),
              "head_sizes": head_sizes, "actor_obs_dim": actor_obs_dim}
    clamp = hp.pop("target_q_clamp", None)
    model = SAC(_Policy, SpacesOnly(obs_dim, act_dim), policy_kwargs=kwargs, seed=seed,
                device="cpu", verbose=0, **hp)
    model.set_logger(Logger(folder=None, output_formats=[]))
    if clamp is not None:  # the original code's clamp on the bootstrapped Q-values
        forward = model.critic_target.forward
        model.critic_target.forward = lambda o, a: tuple(th.clamp(q, -clamp, clamp)
                                                         for q in forward(o, a))
    return model


def sb3_params(model: SAC) -> dict[str, th.Tensor]:
    out = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
    learned = getattr(model, "log_ent_coef", None)
    out["log_ent_coef"] = (learned if learned is not None
                           else th.log(model.ent_coef_tensor).view(1)).detach().clone()
    return out
