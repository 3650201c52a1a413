"""Training stage: a trained run's SAC agents as plain Stable-Baselines3 zips
(`modbot export RUN --format sb3`), for users who keep their SB3 tools.

Each SAC agent becomes `<agent>.zip`, written by SB3's own `SAC("MlpPolicy")` so that
`stable_baselines3.SAC.load` opens it with nothing of modbot installed (tests/test_sb3_export.py
loads it in a process that never imports modbot). What the zip holds:

* the actor: the deployed weights (the moving average where the run keeps one), so that
  `model.predict(x, deterministic=True)` is modbot's action; its log-std head is the current
  weights' (only stochastic actions read it);
* the critics, their targets and the entropy temperature where SB3's MLP critic can hold them
  (plain MLP critics that read the actor's input). LayerNorm critics (the `learn` preset) and
  joint-action critics have no SB3 form: those zips carry SB3's freshly initialized critics,
  and `export.json` says so (`critics`); they predict exactly, but are not a state to go on
  training from.

An agent's model input is not the env observation: it is its view of
`concatenate([clip((obs − mean) / std, ±clip), previous_action])` (the normalizer's statistics
and the view's indices are in `export.json`; the README written beside the zips shows the
NumPy). PPO agents and meta-agents are refused: `--format onnx` exports those.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from torch import nn

from modbot.errors import UserError
from modbot.files import write_atomic
from modbot.train.learners import SacLearner, SpacesOnly
from modbot.train.run_folder import versions
from modbot.train.stacked_sac import head_layers, linear_layers
from modbot.train.system import LearningSystem

ACTIVATIONS = (nn.ReLU, nn.Tanh, nn.ELU, nn.LeakyReLU)  # hidden activations SB3's MlpPolicy takes


def _merged(head: nn.Module) -> tuple[th.Tensor, th.Tensor]:
    """A head's weight and bias as one linear layer (a split head's per-cluster rows stacked)."""
    heads = head_layers(head)
    return th.cat([h.weight for h in heads]), th.cat([h.bias for h in heads])


def _critics_reason(learner: SacLearner) -> str | None:
    """Why this agent's critics have no SB3 form, or None when they do."""
    model = learner.model
    if model.settings.critic_layer_norm:
        return "LayerNorm critics (SB3's critic is a plain MLP)"
    if model.joint_critic:
        return "joint-action critics (they read the other agents' actions, SB3's read the actor's input)"
    return None


def _plain_sac(learner: SacLearner, input_size: int) -> tuple[SAC, str | None]:
    """SB3's own SAC with `learner`'s deployed actor (and its critics where they fit)."""
    source = learner.model
    deployed = (learner.averaged_actor if learner.averaged_actor is not None
                and learner.deploy_average else source.actor)
    hidden = [layer.out_features for layer in linear_layers(deployed.latent_pi)]
    kinds = {type(m) for m in deployed.latent_pi if not isinstance(m, nn.Linear)}
    if len(kinds) != 1 or next(iter(kinds)) not in ACTIVATIONS:
        raise UserError(f"agent '{learner.name}': its actor's layers "
                        f"({[type(m).__name__ for m in deployed.latent_pi]}) have no SB3 "
                        "MlpPolicy form; use --format onnx.")
    act_dim = source.act_dim
    plain = SAC("MlpPolicy", SpacesOnly(input_size, act_dim), device="cpu", verbose=0,
                buffer_size=1, learning_starts=0, gamma=source.settings.gamma,
                tau=source.settings.tau, batch_size=source.settings.batch_size,
                target_entropy=float(source.target_entropy),
                policy_kwargs={"net_arch": hidden, "activation_fn": next(iter(kinds))})
    with th.no_grad():
        for dst, src in zip(linear_layers(plain.actor.latent_pi), linear_layers(deployed.latent_pi)):
            dst.weight.copy_(src.weight)
            dst.bias.copy_(src.bias)
        for dst, src in ((plain.actor.mu, deployed.mu), (plain.actor.log_std, source.actor.log_std)):
            weight, bias = _merged(src)
            dst.weight.copy_(weight)
            dst.bias.copy_(bias)
        reason = _critics_reason(learner)
        if reason is None:
            for dst, src in ((plain.critic, source.critic),
                             (plain.critic_target, source.critic_target)):
                for dst_q, src_q in zip(dst.q_networks, src.q_networks):
                    for a, b in zip(linear_layers(dst_q), linear_layers(src_q)):
                        a.weight.copy_(b.weight)
                        a.bias.copy_(b.bias)
            plain.log_ent_coef.copy_(source.log_ent_coef)
    return plain, reason


def _readme(label: str, agents: list[dict[str, Any]], made_with: dict[str, str]) -> str:
    first = agents[0]
    return f"""# modbot policy '{label}' as Stable-Baselines3 zips

Written by `modbot export --format sb3` (modbot {made_with.get("modbot")}, SB3
{made_with.get("stable-baselines3")}). Each `<agent>.zip` is SB3's own
`SAC("MlpPolicy")` and opens with `stable_baselines3.SAC.load`, modbot not needed.

An agent's model input is its view of the normalized observation and the previous joint action
(zeros after a reset), with the numbers in `export.json`:

```python
import json
import numpy as np
from stable_baselines3 import SAC

spec = json.load(open("export.json"))
norm, agent = spec["normalization"], spec["agents"][0]   # '{first["name"]}'
model = SAC.load(agent["file"])

def model_input(obs, previous_action):
    x = np.asarray(obs, dtype=np.float64)
    if norm["enabled"]:
        x = np.clip((x - np.array(norm["mean"])) / np.array(norm["std"]), -norm["clip"], norm["clip"])
    buffer = np.concatenate([x, previous_action]).astype(np.float32)
    return buffer[agent["input_indices"]]

action, _ = model.predict(model_input(obs, previous_action), deterministic=True)
joint_action[agent["action_indices"]] = action   # the env's action, in its order
```

Critics: {", ".join(f"'{a['name']}' {a['critics']}" for a in agents)}. Where they are not
exported, the zip's critics are SB3's fresh ones: it predicts exactly, but is no state to go on
training from.
"""


def export_sb3(system: LearningSystem, out: Path, label: str) -> dict[str, Any]:
    """Write every SAC agent as `<agent>.zip`, with export.json and README.md, under `out`."""
    if system.meta is not None:
        raise UserError("modbot export --format sb3: policies with a meta-agent are not "
                        "exported (SB3 has no form for its weighting of the agents); export "
                        "the low-level agents' run instead.")
    others = [s.learner.name for s in system.slots if not isinstance(s.learner, SacLearner)]
    if others:
        raise UserError(f"modbot export --format sb3 writes SAC agents; {others} are not SAC "
                        "(use --format onnx, which exports every learner).")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    norm = system.normalizer
    files, agents = [], []
    for slot in system.slots:
        learner = slot.learner
        indices = [int(i) for i in slot.view.buffer_indices]
        plain, reason = _plain_sac(learner, len(indices))
        data = io.BytesIO()
        plain.save(data)
        path = out / f"{learner.name}.zip"
        write_atomic(path, data.getvalue())
        files.append(str(path))
        agents.append({"name": learner.name, "file": path.name, "input_indices": indices,
                       "action_indices": [int(i) for i in slot.action_indices],
                       "action_names": [system.partition.action_names[i]
                                        for i in slot.action_indices],
                       "critics": "exported" if reason is None else f"not exported: {reason}"})
    made_with = versions()
    spec = {"format": "sb3", "policy": label, "versions": made_with,
            "observation": int(system.env.observation_space.shape[0]),
            "previous_action": len(system.partition.action_names),
            "actions": list(system.partition.action_names),
            "normalization": {"enabled": bool(norm.enabled), "mean": norm.mean.tolist(),
                              "std": np.asarray(norm.std).tolist(), "clip": float(norm.clip)},
            "agents": agents}
    write_atomic(out / "export.json", (json.dumps(spec, indent=1) + "\n").encode())
    write_atomic(out / "README.md", _readme(label, agents, made_with).encode())
    return {"out": str(out), "files": files, "policy": label, "format": "sb3",
            "observation": spec["observation"], "actions": spec["actions"],
            "critics": {a["name"]: a["critics"] for a in agents}}
