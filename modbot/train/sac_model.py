"""Training stage: modbot's own SAC agent: its networks, settings and temperature as plain
tensors, with no Stable-Baselines3 object in it.

The update is `modbot/train/stacked_sac.py` (N such agents in one batched step, N = 1 included),
its arithmetic `modbot/train/sac_math.py`. SB3's `SAC` stays the reference the tests hold both
to (tests/test_stacked_sac.py, tests/test_sac_model.py) and the format `modbot export --format
sb3` writes.

Layout: the module names are SB3's (`actor.latent_pi.0.weight`, `critic.qf0.0.weight`,
`critic_target.qf1.2.bias`, ...), so the state dict of an SB3 policy loads as it is: that is how
checkpoints of modbot before its own SAC (SB3 zips) still load. The weights are drawn in SB3's
order from the same seeding, so a seed gives the initial weights SB3's `SAC` would have given.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from torch import nn

from modbot.errors import UserError
from modbot.train.hyperparameters import NO_GSDE
from modbot.train.replay import ReplayBuffer

ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-8  # torch.optim.Adam's defaults, as SB3's SAC uses them


def seed_everything(seed: int) -> None:
    """Python's, NumPy's global and torch's generators, as SB3's `set_random_seed` seeds them
    when it builds a model (NumPy's global generator then draws the replay batches)."""
    random.seed(seed)
    np.random.seed(seed)
    th.manual_seed(seed)


def _mlp(in_features: int, hidden: list[int], out_features: int | None,
         layer_norm: bool = False) -> nn.Sequential:
    """SB3's `create_mlp` with ReLU (Linear → [LayerNorm →] ReLU per hidden layer, then a linear
    output unless `out_features` is None)."""
    layers: list[nn.Module] = []
    last = in_features
    for width in hidden:
        layers += [nn.Linear(last, width), *([nn.LayerNorm(width)] if layer_norm else []),
                   nn.ReLU()]
        last = width
    if out_features is not None:
        layers.append(nn.Linear(last, out_features))
    return nn.Sequential(*layers)


class SplitLinear(nn.Module):
    """One `nn.Linear` head per cluster; the outputs are concatenated in cluster order (the
    paper's "decentralized single agent": modbot/train/split_policy.py says why it equals one
    linear layer)."""

    def __init__(self, in_features: int, head_sizes: list[int]):
        super().__init__()
        self.head_sizes = list(head_sizes)
        self.heads = nn.ModuleList(nn.Linear(in_features, n) for n in head_sizes)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.cat([head(x) for head in self.heads], dim=-1)


class SacActor(nn.Module):
    """latent_pi (hidden layers) → mean and log-std heads (one per cluster with `head_sizes`,
    the paper's decentralized single agent). `input_size`: it reads only the first
    `input_size` values of its model input (a joint-action critic's agent), None: all."""

    def __init__(self, in_features: int, act_dim: int, hidden: list[int],
                 head_sizes: list[int] | None = None):
        super().__init__()
        self.latent_pi = _mlp(in_features, hidden, None)
        last = hidden[-1] if hidden else in_features
        self.mu = nn.Linear(last, act_dim)
        self.log_std = nn.Linear(last, act_dim)
        if head_sizes is not None:  # drawn after SB3's plain heads, as SB3's policy draws them
            if sum(head_sizes) != act_dim:
                raise ValueError(f"head sizes {head_sizes} do not add up to the action size")
            self.mu = SplitLinear(last, head_sizes)
            self.log_std = SplitLinear(last, head_sizes)


class SacCritic(nn.Module):
    """Two Q-networks over [model input, action]; `layer_norm`: Linear → LayerNorm → ReLU per
    hidden layer (the `critic_layer_norm` switch, docs/training.md)."""

    def __init__(self, in_features: int, hidden: list[int], layer_norm: bool):
        super().__init__()
        self.qf0 = _mlp(in_features, hidden, 1)
        self.qf1 = _mlp(in_features, hidden, 1)
        if layer_norm:  # SB3-era modbot drew the plain critics first, then replaced them
            self.qf0 = _mlp(in_features, hidden, 1, layer_norm=True)
            self.qf1 = _mlp(in_features, hidden, 1, layer_norm=True)

    @property
    def q_networks(self) -> list[nn.Sequential]:
        return [self.qf0, self.qf1]

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Both Q-values [B, 1] of (model input, action) rows, as SB3's critic returns them
        (for reading a trained critic; the update runs modbot/train/sac_math.py)."""
        x = th.cat([obs, actions], dim=-1)
        return tuple(q(x) for q in self.q_networks)


class SacNetworks(nn.Module):
    """actor, critic and critic_target: the parameter names of SB3's SAC policy."""

    def __init__(self, actor: SacActor, critic: SacCritic, critic_target: SacCritic):
        super().__init__()
        self.actor, self.critic, self.critic_target = actor, critic, critic_target


@dataclass(frozen=True)
class SacSettings:
    """A SAC agent's hyper-parameters (modbot/train/hyperparameters.py checks their ranges)."""
    hidden: list[int]
    learning_rate: float
    gamma: float
    tau: float
    batch_size: int
    buffer_size: int
    learning_starts: int
    train_freq: int
    gradient_steps: int
    target_update_interval: int
    ent_coef: str | float
    target_entropy: str | float
    critic_layer_norm: bool
    target_q_clamp: float | None
    actor_average_tau: float | None

    @staticmethod
    def from_hyperparameters(hp: dict[str, Any]) -> "SacSettings":
        hp = dict(hp)
        if hp.pop("use_sde", False):
            raise UserError(f"SAC {NO_GSDE}")
        hp.pop("sde_sample_freq", None)
        clamp, average = hp.pop("target_q_clamp", None), hp.pop("actor_average_tau", None)
        settings = SacSettings(
            hidden=list(hp.pop("net_arch", [64, 64])),
            learning_rate=float(hp.pop("learning_rate", 3e-4)),
            gamma=float(hp.pop("gamma", 0.99)), tau=float(hp.pop("tau", 0.005)),
            batch_size=int(hp.pop("batch_size", 256)),
            buffer_size=int(hp.pop("buffer_size", 1_000_000)),
            learning_starts=int(hp.pop("learning_starts", 100)),
            train_freq=int(hp.pop("train_freq", 1)),
            gradient_steps=int(hp.pop("gradient_steps", 1)),
            target_update_interval=int(hp.pop("target_update_interval", 1)),
            ent_coef=hp.pop("ent_coef", "auto"), target_entropy=hp.pop("target_entropy", "auto"),
            critic_layer_norm=bool(hp.pop("critic_layer_norm", False)),
            target_q_clamp=None if clamp is None else float(clamp),
            actor_average_tau=None if average is None else float(average))
        if hp:  # the rules admit no other key; a new rule without a setting lands here
            raise UserError(f"SAC hyper-parameters {sorted(hp)}: not settings of modbot's SAC.")
        return settings


class SacModel:
    """One SAC agent: networks, temperature, target entropy, replay buffer and settings.

    `obs_dim`: its model input (an observation view, plus a joint-action critic's other
    actions); `actor_obs_dim`: the part of it the actor reads (None: all); `head_sizes`: split
    mean and log-std heads."""

    def __init__(self, obs_dim: int, act_dim: int, settings: SacSettings, seed: int,
                 head_sizes: list[int] | None = None, actor_obs_dim: int | None = None):
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.actor_obs_dim = None if actor_obs_dim is None else int(actor_obs_dim)
        self.head_sizes = None if head_sizes is None else list(head_sizes)
        self.settings = s = settings
        seed_everything(seed)
        hidden = s.hidden
        self.actor = SacActor(self.actor_obs_dim or self.obs_dim, act_dim, hidden, head_sizes)
        critic_in = self.obs_dim + act_dim
        self.critic = SacCritic(critic_in, hidden, s.critic_layer_norm)
        self.critic_target = SacCritic(critic_in, hidden, s.critic_layer_norm)  # drawn, as SB3
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.networks = SacNetworks(self.actor, self.critic, self.critic_target)
        self.networks.requires_grad_(False)  # the update is written out: no autograd
        ent = s.ent_coef
        self.learn_ent_coef = isinstance(ent, str)
        initial = float(ent.split("_")[1]) if isinstance(ent, str) and "_" in ent else (
            1.0 if isinstance(ent, str) else float(ent))
        self.log_ent_coef = th.log(th.ones(1) * initial)
        # a fixed coefficient is used as given (its exp(log) would round differently)
        self.fixed_ent_coef = None if self.learn_ent_coef else initial
        self.target_entropy = (float(-np.float32(act_dim)) if s.target_entropy == "auto"
                               else float(s.target_entropy))
        self.replay_buffer = ReplayBuffer(s.buffer_size, self.obs_dim, act_dim)
        self.n_updates = 0

    @property
    def joint_critic(self) -> bool:
        return self.actor_obs_dim is not None

    # ------------------------------------------------------------------ plain-tensor state
    def state(self) -> dict[str, np.ndarray]:
        """Everything but the replay buffer and the optimizer moments, as named arrays."""
        out = {f"networks/{k}": v.numpy().copy() for k, v in self.networks.state_dict().items()}
        out["log_ent_coef"] = self.log_ent_coef.numpy().copy()
        out["n_updates"] = np.array(self.n_updates, dtype=np.int64)
        return out

    def load_networks(self, state_dict: dict[str, th.Tensor], where: str,
                      agent: str = "this agent") -> None:
        """Weights by SB3 policy name (a modbot checkpoint's or an SB3 zip's `policy` entry)."""
        own = self.networks.state_dict()
        if set(state_dict) != set(own):
            missing, extra = sorted(set(own) - set(state_dict)), sorted(set(state_dict) - set(own))
            raise UserError(f"{where}: its weights do not fit {agent} as this run's config "
                            f"builds it (missing {missing[:4]}, unexpected {extra[:4]}; a "
                            "checkpoint of another experiment?).")
        for key, value in state_dict.items():
            if tuple(value.shape) != tuple(own[key].shape):
                raise UserError(f"{where}: its weights do not fit {agent} as this run's config "
                                f"builds it ({key} has shape {tuple(value.shape)}, the config's "
                                f"{tuple(own[key].shape)}; a checkpoint of another experiment?).")
        self.networks.load_state_dict({k: th.as_tensor(v, dtype=th.float32)
                                       for k, v in state_dict.items()})
