"""`modbot export --format onnx`: every agent's actor and the joint policy, run with
onnxruntime, give modbot's deterministic actions (normalizer included) to 1e-5."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from modbot.spec.base import PACKAGE_EXAMPLES, SCENARIOS_DIR
from modbot.train.runs import system_from_run

ort = pytest.importorskip("onnxruntime", reason="onnxruntime is a test dependency (pyproject)")

CLI = [sys.executable, "-m", "modbot.cli.main"]


def _observations(system, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations around the normalizer's statistics (and far outside, where it clips), and
    previous actions in [-1, 1]."""
    rng = np.random.default_rng(seed)
    norm = system.normalizer
    scale = rng.choice([0.5, 2.0, 8.0], size=(n, 1))
    obs = norm.mean + scale * norm.std * rng.standard_normal((n, len(norm.mean)))
    return obs, rng.uniform(-1, 1, (n, len(system.partition.action_names)))


def _check(run_dir, tmp_path):
    out = tmp_path / "onnx"
    r = subprocess.run(CLI + ["export", str(run_dir), "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    files = json.loads(r.stdout)["files"]
    system, _ = system_from_run(run_dir)
    obs, prev = _observations(system, 1000, 0)
    sessions = {f.rsplit("/", 1)[-1][:-5]: ort.InferenceSession(f) for f in files}
    feed = {"observation": obs.astype(np.float32), "previous_action": prev.astype(np.float32)}
    joint = sessions.pop("policy").run(None, feed)[0]
    expected_joint = []
    for i in range(len(obs)):
        system.previous_action = prev[i]
        norm = system.normalizer(obs[i])
        parts = [slot.learner.deterministic_action(system.with_actions(
            slot, slot.view(norm, prev[i]), None)) for slot in system.slots]
        expected_joint.append(system.joint_action(parts))
        for slot, part in zip(system.slots, parts):
            sessions[slot.learner.name]  # one file per learner
    expected_joint = np.array(expected_joint)
    np.testing.assert_allclose(joint, expected_joint, rtol=0, atol=1e-5)
    for slot in system.slots:
        got = sessions[slot.learner.name].run(None, feed)[0]
        np.testing.assert_allclose(got, expected_joint[:, slot.action_indices], rtol=0, atol=1e-5)
    assert np.abs(expected_joint).max() > 0.1  # the test is not trivially zeros
    return system


def test_shipped_two_agent_policy_exports_to_onnx(tmp_path):
    system = _check(PACKAGE_EXAMPLES / "grasp-two-sac", tmp_path)
    # and matches what evaluation runs (the compiled actors) on real episodes' observations
    env = system.env
    obs, _ = env.reset(seed=5)
    system.reset_episode()
    session = ort.InferenceSession(str(tmp_path / "onnx" / "policy.onnx"))
    prev = np.zeros(8)
    for step in range(30):
        action = system.act_deterministic(obs, step)
        got = session.run(None, {"observation": obs[None].astype(np.float32),
                                 "previous_action": prev[None].astype(np.float32)})[0][0]
        np.testing.assert_allclose(got, action, rtol=0, atol=1e-5)
        prev = action
        obs, *_ = env.step(action)


@pytest.mark.parametrize("experiment, partition", [
    ("paper/split-sac", None),  # one learner, one head per agent
    ("paper/sac-ppo", None),  # a PPO actor (clipped mean) beside a SAC one
    ("paper/two-sac", "two-sac-joint-critic"),  # actors beside joint-action critics
])
def test_other_learner_shapes_export(tmp_path, experiment, partition):
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    path = SCENARIOS_DIR / "experiments" / f"{experiment}.yaml"
    overrides = {"train": {"steps": 300, "checkpoint_every": 300},
                 "evaluation": {"every": 300, "episodes": 1}}
    if partition:
        overrides["partition"] = partition
    spec, _ = load_experiment_spec(str(path), overrides)
    run = tmp_path / "run"
    Trainer(spec, run, progress=False).train(300)
    _check(run, tmp_path)


def test_a_meta_agent_policy_is_refused_clearly(tmp_path):
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    spec, _ = load_experiment_spec(str(SCENARIOS_DIR / "experiments" / "paper" /
                                       "meta-ppo-two-sac.yaml"),
                                   {"train": {"steps": 200, "checkpoint_every": 200},
                                    "evaluation": {"every": 200, "episodes": 1}})
    run = tmp_path / "run"
    Trainer(spec, run, progress=False).train(200)
    r = subprocess.run(CLI + ["export", str(run)], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "Traceback" not in r.stderr and "meta-agent" in r.stderr
