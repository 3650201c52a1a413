"""`modbot export --format sb3`: every SAC agent as a zip that plain SB3 opens (in a process that
never imports modbot) and whose deterministic actions, on the inputs export.json describes, are
modbot's to 1e-5; critics exported where SB3's MLP critic can hold them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import torch as th

from modbot.spec.base import PACKAGE_EXAMPLES, SCENARIOS_DIR
from modbot.train.runs import system_from_run

CLI = [sys.executable, "-m", "modbot.cli.main"]

# Run in a fresh interpreter: SB3 alone loads each zip and predicts on the inputs built as the
# export's README says; it fails if loading pulled in modbot.
PLAIN_SB3 = r"""
import json, sys
import numpy as np
from stable_baselines3 import SAC

folder, data = sys.argv[1], np.load(sys.argv[2])
spec = json.load(open(f"{folder}/export.json"))
norm = spec["normalization"]
x = data["obs"]
if norm["enabled"]:
    x = np.clip((x - np.array(norm["mean"])) / np.array(norm["std"]), -norm["clip"], norm["clip"])
buffer = np.concatenate([x, data["prev"]], axis=1).astype(np.float32)
joint = np.zeros((len(x), len(spec["actions"])))
q = {}
for agent in spec["agents"]:
    model = SAC.load(f"{folder}/{agent['file']}", device="cpu")
    inputs = buffer[:, agent["input_indices"]]
    action, _ = model.predict(inputs, deterministic=True)
    joint[:, agent["action_indices"]] = action
    import torch
    with torch.no_grad():
        qs = model.critic(torch.as_tensor(inputs), torch.as_tensor(action, dtype=torch.float32))
    q[agent["name"]] = [v.numpy().ravel().tolist() for v in qs]
assert not any(m == "modbot" or m.startswith("modbot.") for m in sys.modules), "needed modbot"
print(json.dumps({"joint": joint.tolist(), "q": q}))
"""


def _observations(system, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    norm = system.normalizer
    scale = rng.choice([0.5, 2.0, 8.0], size=(n, 1))  # 8σ: where the normalizer clips
    obs = norm.mean + scale * norm.std * rng.standard_normal((n, len(norm.mean)))
    return obs, rng.uniform(-1, 1, (n, len(system.partition.action_names)))


def _export_and_load(run_dir, tmp_path):
    out = tmp_path / "sb3"
    r = subprocess.run(CLI + ["export", str(run_dir), "--format", "sb3", "--out", str(out),
                              "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    system, _ = system_from_run(run_dir)
    obs, prev = _observations(system, 200, 0)
    np.savez(tmp_path / "inputs.npz", obs=obs, prev=prev)
    plain = subprocess.run([sys.executable, "-c", PLAIN_SB3, str(out), str(tmp_path / "inputs.npz")],
                           capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert plain.returncode == 0, plain.stderr
    got = json.loads(plain.stdout)
    expected = []
    for i in range(len(obs)):
        norm = system.normalizer(obs[i])
        parts = [slot.learner.deterministic_action(system.with_actions(
            slot, slot.view(norm, prev[i]), None)) for slot in system.slots]
        expected.append(system.joint_action(parts))
    expected = np.array(expected)
    np.testing.assert_allclose(np.array(got["joint"]), expected, rtol=0, atol=1e-5)
    assert np.abs(expected).max() > 0.1  # not trivially zeros
    return result, got, system, obs, prev, out


def test_shipped_two_agent_policy_exports_to_plain_sb3(tmp_path):
    result, _, system, _, _, out = _export_and_load(PACKAGE_EXAMPLES / "grasp-two-sac", tmp_path)
    assert sorted(p.rsplit("/", 1)[-1] for p in result["files"]) == sorted(
        f"{s.learner.name}.zip" for s in system.slots)
    spec = json.loads((out / "export.json").read_text())
    # The shipped policy has LayerNorm critics (the learn preset): no SB3 form, said plainly.
    assert all(a["critics"].startswith("not exported: LayerNorm") for a in spec["agents"])
    assert "SAC.load" in (out / "README.md").read_text()


def _tiny_run(tmp_path, experiment: str, steps: int):
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    spec, _ = load_experiment_spec(str(SCENARIOS_DIR / "experiments" / f"{experiment}.yaml"),
                                   {"train": {"steps": steps, "checkpoint_every": steps},
                                    "evaluation": {"every": steps, "episodes": 1}})
    run = tmp_path / "run"
    Trainer(spec, run, progress=False).train(steps)
    return run


def test_plain_mlp_critics_are_exported_with_their_weights(tmp_path):
    run = _tiny_run(tmp_path, "paper/two-sac", 300)
    result, got, system, obs, prev, _ = _export_and_load(run, tmp_path)
    assert set(result["critics"].values()) == {"exported"}
    joint = np.array(got["joint"])
    for slot in system.slots:  # SB3's critics give modbot's Q-values at the same inputs
        model = slot.learner.model
        inputs = np.array([slot.view(system.normalizer(o), p) for o, p in zip(obs, prev)],
                          dtype=np.float32)
        with th.no_grad():
            q = model.critic(th.as_tensor(inputs),
                             th.as_tensor(joint[:, slot.action_indices], dtype=th.float32))
        for mine, theirs in zip(q, got["q"][slot.learner.name]):
            np.testing.assert_allclose(np.array(theirs), mine.numpy().ravel(), rtol=0, atol=1e-5)


def test_ppo_agents_are_refused_with_the_format_that_exports_them(tmp_path):
    run = _tiny_run(tmp_path, "paper/sac-ppo", 200)
    r = subprocess.run(CLI + ["export", str(run), "--format", "sb3", "--out",
                              str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "--format onnx" in r.stderr and "not SAC" in r.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
