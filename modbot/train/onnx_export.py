"""Training stage: a trained run's deterministic policy as ONNX (`modbot export RUN --format onnx`).

Each learner's actor becomes `<learner>.onnx`, and the whole joint policy `policy.onnx`, with the
observation normalizer folded in, so that a robot (or any ONNX runtime) needs nothing of modbot:

    inputs   observation      [batch, obs_dim]  float32, the env's raw observation
             previous_action  [batch, n_actions] float32, the joint action of the step before
                                                 (zeros at a reset; only views that observe
                                                 the other agents' previous actions read it)
    output   action           [batch, cluster]  (policy.onnx: [batch, n_actions], env order)

The graph is the same computation as `LearningSystem.act_deterministic`: clip((obs − mean)/std,
±clip), each agent's view gathered from [normalized obs, previous action], its MLP, tanh (SAC)
or clip (PPO); tests/test_onnx_export.py runs it with onnxruntime against modbot's actions.
The graph is built from the weights directly (onnx.helper), not traced through torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from modbot.errors import UserError
from modbot.train.system import LearningSystem
from modbot.files import write_atomic

OPSET = 17


def _onnx():
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise UserError("modbot export --format onnx needs the `onnx` package: "
                        "pip install 'modbot[onnx]' (or pip install onnx).") from None
    return onnx, TensorProto, helper, numpy_helper


class _Graph:
    """Nodes and initializers of one ONNX graph, with fresh names."""

    def __init__(self):
        self.onnx, self.TensorProto, self.helper, self.numpy_helper = _onnx()
        self.nodes, self.initializers, self._count = [], [], 0

    def name(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, stem: str, value: np.ndarray) -> str:
        name = self.name(stem)
        self.initializers.append(self.numpy_helper.from_array(np.asarray(value), name))
        return name

    def op(self, kind: str, inputs: list[str], stem: str | None = None, **attrs) -> str:
        out = self.name(stem or kind.lower())
        self.nodes.append(self.helper.make_node(kind, inputs, [out], **attrs))
        return out

    def model(self, outputs: list[tuple[str, str, int]], obs_dim: int, n_act: int,
              doc: str):
        h, T = self.helper, self.TensorProto
        inputs = [h.make_tensor_value_info("observation", T.FLOAT, ["batch", obs_dim]),
                  h.make_tensor_value_info("previous_action", T.FLOAT, ["batch", n_act])]
        outs = []
        for source, name, size in outputs:
            self.nodes.append(h.make_node("Identity", [source], [name]))
            outs.append(h.make_tensor_value_info(name, T.FLOAT, ["batch", size]))
        graph = h.make_graph(self.nodes, "modbot_policy", inputs, outs, self.initializers)
        model = h.make_model(graph, opset_imports=[h.make_opsetid("", OPSET)],
                             producer_name="modbot", doc_string=doc)
        self.onnx.checker.check_model(model)
        return model


def _normalized(g: _Graph, system: LearningSystem) -> str:
    norm = system.normalizer
    if not norm.enabled:
        return "observation"
    x = g.op("Sub", ["observation", g.const("mean", norm.mean.astype(np.float32))])
    x = g.op("Div", [x, g.const("std", norm.std.astype(np.float32))])
    return g.op("Clip", [x, g.const("low", np.array(-norm.clip, np.float32)),
                         g.const("high", np.array(norm.clip, np.float32))])


def _actor(g: _Graph, system: LearningSystem, slot, buffer: str) -> str:
    """One slot's action [batch, len(slot.action_indices)] from the gathered buffer."""
    actor = slot.learner.numpy_actor()  # the deployed weights (a SAC actor's average if kept)
    x = g.op("Gather", [buffer, g.const("view", slot.view.buffer_indices.astype(np.int64))],
             axis=1)
    if actor.input_size is not None and actor.input_size != slot.view.size:
        raise UserError(f"agent '{slot.learner.name}': its actor reads {actor.input_size} "
                        f"inputs, its view has {slot.view.size}.")
    for kind, params in actor.layers:
        if kind == "linear":
            w, b = params
            x = g.op("MatMul", [x, g.const("w", w.astype(np.float32))])
            x = g.op("Add", [x, g.const("b", b.astype(np.float32))])
        elif kind == "relu":
            x = g.op("Relu", [x])
        elif kind == "tanh":
            x = g.op("Tanh", [x])
        else:
            x = g.op("Clip", [x, g.const("low", np.array(-1.0, np.float32)),
                              g.const("high", np.array(1.0, np.float32))])
    return x


def export_onnx(system: LearningSystem, out: Path, label: str) -> dict[str, Any]:
    """Write every learner's actor and the joint policy under `out`; the paths written."""
    if system.meta is not None:
        raise UserError("modbot export: policies with a meta-agent are not exported (its "
                        "weighting of the agents' commands every `period` steps is state the "
                        "graph would have to carry); export the low-level agents' run instead.")
    obs_dim = system.env.observation_space.shape[0]
    n_act = len(system.partition.action_names)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []

    def write(model, name: str) -> None:
        path = out / name
        write_atomic(path, model.SerializeToString())
        files.append(str(path))

    doc = (f"modbot policy '{label}': inputs observation [batch, {obs_dim}], previous_action "
           f"[batch, {n_act}] (float32); normalizer folded in.")
    for slot in system.slots:
        g = _Graph()
        buffer = g.op("Concat", [_normalized(g, system), "previous_action"], axis=1)
        action = _actor(g, system, slot, buffer)
        write(g.model([(action, "action", len(slot.action_indices))], obs_dim, n_act,
                      doc + f" Output: agent '{slot.learner.name}' "
                      f"({', '.join(system.partition.action_names[i] for i in slot.action_indices)})."),
              f"{slot.learner.name}.onnx")
    g = _Graph()
    buffer = g.op("Concat", [_normalized(g, system), "previous_action"], axis=1)
    parts = [_actor(g, system, slot, buffer) for slot in system.slots]
    joint = g.op("Concat", parts, axis=1) if len(parts) > 1 else parts[0]
    order = np.argsort(np.concatenate([s.action_indices for s in system.slots]))
    action = g.op("Gather", [joint, g.const("order", order.astype(np.int64))], axis=1)
    write(g.model([(action, "action", n_act)], obs_dim, n_act,
                  doc + f" Output: the joint action ({', '.join(system.partition.action_names)})."),
          "policy.onnx")
    return {"out": str(out), "files": files, "policy": label, "observation": obs_dim,
            "actions": list(system.partition.action_names)}
