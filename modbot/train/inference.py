"""Training stage: a trained policy's deterministic action computed with NumPy (modbot's SAC,
SB3's PPO).

The same numbers as the torch forward pass (SB3's `predict(obs, deterministic=True)` for PPO;
tested), without PyTorch's
per-call overhead, which dominates for these small networks: evaluation, sweeps and traces
step an env of ~0.1-0.5 ms per step, and SB3's predict alone costs about as much per agent.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3 import PPO
from torch import nn

from modbot.train.sac_model import SacModel, SplitLinear


def _linear(module: nn.Module) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(module, SplitLinear):
        weights = [h.weight.detach().numpy() for h in module.heads]
        biases = [h.bias.detach().numpy().copy() for h in module.heads]
        return np.concatenate(weights).T.astype(np.float64), np.concatenate(biases)
    # Copies, so that the arrays keep these weights after the module's change in place.
    return module.weight.detach().numpy().T.astype(np.float64), module.bias.detach().numpy().copy()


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
    """`actor(obs) -> action in [-1, 1]` for modbot's SAC (tanh-squashed mean) and SB3's PPO
    (clipped mean) with MLP policies, split heads and joint-action critics."""

    def __init__(self, model: SacModel | PPO, actor: nn.Module | None = None):
        """`actor`: SAC weights to use instead of the model's own (e.g. their running average,
        learners.SacLearner), of the same structure."""
        self.input_size = None  # set: the actor reads only the first input_size values
        if isinstance(model, SacModel):
            actor = model.actor if actor is None else actor
            self.input_size = model.actor_obs_dim
            self.layers = _layers(actor.latent_pi) + [("linear", _linear(actor.mu)), ("tanh", None)]
        elif isinstance(model, PPO):
            policy = model.policy
            if type(policy.pi_features_extractor).__name__ != "FlattenExtractor":
                raise TypeError("no NumPy version of features extractor "
                                f"{type(policy.pi_features_extractor).__name__}")
            self.layers = _layers(policy.mlp_extractor.policy_net) + [
                ("linear", _linear(policy.action_net)), ("clip", None)]
        else:
            raise TypeError(f"no NumPy actor for {type(model).__name__}")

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


class BatchedActors:
    """Several agents' `NumpyActor`s evaluated as one batch: one gather of all inputs, then one
    batched matmul per layer instead of one per agent and layer.

    Agents whose MLPs share their hidden sizes and activations qualify (any input and output
    sizes: inputs are zero-padded, outputs sliced). The gather indexes
    `concatenate([obs, previous_action, [0]])`, the last entry feeding the padding. Weights are
    float32, the precision SB3's own `predict` runs at.
    """

    def __init__(self, actors: list[NumpyActor], input_indices: list[np.ndarray]):
        kinds = [[k for k, _ in a.layers] for a in actors]
        if any(k != kinds[0] for k in kinds):
            raise ValueError("the actors' layers differ")
        linears = [[p for k, p in a.layers if k == "linear"] for a in actors]
        hidden = [[w.shape[1] for w, _ in ls[:-1]] for ls in linears]
        if any(h != hidden[0] for h in hidden):
            raise ValueError("the actors' hidden sizes differ")
        self.kinds = kinds[0]
        self.out_sizes = [ls[-1][0].shape[1] for ls in linears]
        width = max(len(i) for i in input_indices)
        sentinel = -1  # the appended 0: padding inputs multiply zero weights anyway
        self.index = np.full((len(actors), width), sentinel, dtype=np.intp)
        for a, idx in enumerate(input_indices):
            self.index[a, :len(idx)] = idx
        self.weights = []
        for layer in range(len(linears[0])):
            rows = width if layer == 0 else hidden[0][layer - 1]
            cols = max(ls[layer][0].shape[1] for ls in linears)
            w = np.zeros((len(actors), rows, cols), dtype=np.float32)
            b = np.zeros((len(actors), 1, cols), dtype=np.float32)
            for a, ls in enumerate(linears):
                wa, ba = ls[layer]
                w[a, :wa.shape[0], :wa.shape[1]] = wa
                b[a, 0, :wa.shape[1]] = ba
            self.weights.append((w, b))
        self._equal_outputs = len(set(self.out_sizes)) == 1
        self._source: np.ndarray | None = None

    def __call__(self, obs: np.ndarray, previous_action: np.ndarray) -> np.ndarray:
        """All agents' actions (float32), concatenated in agent order."""
        n, m = len(obs), len(previous_action)
        source = self._source
        if source is None or len(source) != n + m + 1:
            source = self._source = np.zeros(n + m + 1, dtype=np.float32)  # last: the padding 0
        source[:n] = obs
        source[n:n + m] = previous_action
        x = source.take(self.index)[:, None, :]  # (agents, 1, inputs)
        layer = 0
        for kind in self.kinds:
            if kind == "linear":
                w, b = self.weights[layer]
                x = np.matmul(x, w)
                x += b
                layer += 1
            elif kind == "relu":
                np.maximum(x, 0.0, out=x)
            elif kind == "tanh":
                np.tanh(x, out=x)
            else:
                np.minimum(np.maximum(x, -1.0, out=x), 1.0, out=x)
        x = x[:, 0, :]
        if self._equal_outputs:
            return x.reshape(-1)
        return np.concatenate([x[a, :k] for a, k in enumerate(self.out_sizes)])


ACTIVATIONS = {"relu": 1, "tanh": 2, "clip": 3}


class CompiledActors:
    """Normalizer, every agent's actor and the joint action in one compiled call
    (compiled_actors.c), the same numbers as the normalizer then `NumpyActor`/`BatchedActors`
    to float32 rounding. `None` from `build` where it is not compiled or an actor has a layer it
    does not know; callers then use those."""

    def __init__(self, module, plan: tuple, n_action: int):
        self._act, self.plan, self.n_action = module.act, plan, n_action

    @staticmethod
    def build(actors: list[NumpyActor], input_indices: list[np.ndarray],
              output_indices: list[np.ndarray], normalizer, n_action: int) -> "CompiledActors | None":
        from modbot.compiled import load_extension

        module = load_extension("modbot_compiled_actors")
        if module is None:
            return None
        agents = []
        for actor, inputs, outputs in zip(actors, input_indices, output_indices):
            layers: list[list] = []
            for kind, params in actor.layers:
                if kind == "linear":
                    w, b = params
                    layers.append([np.ascontiguousarray(w, dtype=np.float32),
                                   np.ascontiguousarray(b, dtype=np.float32), 0])
                elif not layers or layers[-1][2] != 0:  # an activation with no linear before it
                    return None
                else:
                    layers[-1][2] = ACTIVATIONS[kind]
            if actor.input_size is not None and actor.input_size != len(inputs):
                return None
            agents.append((np.ascontiguousarray(inputs, dtype=np.intp),
                           np.ascontiguousarray(outputs, dtype=np.intp),
                           tuple(tuple(layer) for layer in layers)))
        if normalizer.enabled:
            mean, std = normalizer.mean, normalizer.cached_std()
        else:
            mean = std = None
        return CompiledActors(module, (mean, std, float(normalizer.clip), tuple(agents)), n_action)

    def __call__(self, obs: np.ndarray, previous_action: np.ndarray) -> np.ndarray:
        """The joint action (float64) from the raw observation and the previous joint action."""
        return self._act(self.plan, obs, previous_action, self.n_action)
