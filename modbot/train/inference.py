"""Training stage: a trained SB3 policy's deterministic action computed with NumPy.

The same numbers as `model.predict(obs, deterministic=True)` (tested), without PyTorch's
per-call overhead, which dominates for these small networks: evaluation, sweeps and traces
step an env of ~0.1-0.5 ms per step, and SB3's predict alone costs about as much per agent.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

from modbot.train.split_policy import LeadingSlice, SplitLinear


def _linear(module: nn.Module) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(module, SplitLinear):
        weights = [h.weight.detach().numpy() for h in module.heads]
        biases = [h.bias.detach().numpy() for h in module.heads]
        return np.concatenate(weights).T.astype(np.float64), np.concatenate(biases)
    return module.weight.detach().numpy().T.astype(np.float64), module.bias.detach().numpy()


def _layers(seq: nn.Sequential) -> list[tuple[str, tuple[np.ndarray, np.ndarray] | None]]:
    out = []
    for m in seq:
        if isinstance(m, nn.Linear):
            out.append(("linear", _linear(m)))
        elif isinstance(m, nn.ReLU):
            out.append(("relu", None))
        elif isinstance(m, nn.Tanh):
            out.append(("tanh", None))
        else:
            raise TypeError(f"no NumPy version of layer {type(m).__name__}")
    return out


class NumpyActor:
    """`actor(obs) -> action in [-1, 1]` for SB3 SAC (tanh-squashed mean) and PPO (clipped
    mean) with MLP policies, split heads and joint-action critics."""

    def __init__(self, model: SAC | PPO):
        if isinstance(model, SAC):
            actor = model.actor
            extractor = actor.features_extractor
            self.layers = _layers(actor.latent_pi) + [("linear", _linear(actor.mu)), ("tanh", None)]
        elif isinstance(model, PPO):
            policy = model.policy
            extractor = policy.pi_features_extractor
            self.layers = _layers(policy.mlp_extractor.policy_net) + [
                ("linear", _linear(policy.action_net)), ("clip", None)]
        else:
            raise TypeError(f"no NumPy actor for {type(model).__name__}")
        if isinstance(extractor, LeadingSlice):
            self.input_size = extractor.size
        elif isinstance(extractor, FlattenExtractor):
            self.input_size = None
        else:
            raise TypeError(f"no NumPy version of features extractor {type(extractor).__name__}")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if self.input_size is not None:
            x = x[: self.input_size]
        for kind, params in self.layers:
            if kind == "linear":
                w, b = params
                x = x @ w + b
            elif kind == "relu":
                x = np.maximum(x, 0.0)
            elif kind == "tanh":
                x = np.tanh(x)
            else:
                x = np.clip(x, -1.0, 1.0)
        return x
