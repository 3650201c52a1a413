"""SAC's `actor_average_tau` (docs/training.md): the deployed policy is an exponential moving
average of the actor's weights, on real SB3 SAC, MuJoCo and Pinocchio. The average follows its
definition after every update (SB3's and the stacked one), training itself is unchanged (the
current weights and every metric of the run equal those of the same run without the switch),
and the average is what a saved run deploys: evaluation, resume, ONNX export."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
import torch as th

from modbot.errors import UserError
from modbot.spec.experiment import load_experiment_spec
from modbot.train.algorithms import resolve_hyperparameters
from modbot.train.inference import NumpyActor
from modbot.train.learners import SacLearner
from modbot.train.runs import run_figures, system_from_run
from modbot.train.trainer import Trainer

CLI = [sys.executable, "-m", "modbot.cli.main"]


def _actor_params(module) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in module.parameters()]


def test_the_average_follows_its_definition_after_every_update():
    hp = resolve_hyperparameters("sac", "learn", {"actor_average_tau": 0.1, "batch_size": 16},
                                 "test")
    learner = SacLearner("A", obs_dim=5, act_dim=2, hp=hp, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(16):
        learner.store(rng.standard_normal(5).astype(np.float32), rng.uniform(-1, 1, 2),
                      float(rng.standard_normal()), rng.standard_normal(5).astype(np.float32),
                      False, False)
    expected = _actor_params(learner.model.actor)  # the average starts at the initial weights
    np.testing.assert_array_equal(_actor_params(learner.averaged_actor)[0], expected[0])
    for step in range(16, 26):
        assert learner.after_step(step, np.zeros(5), False)
        current = _actor_params(learner.model.actor)
        expected = [a + 0.1 * (w - a) for a, w in zip(expected, current)]
        for got, want, now in zip(_actor_params(learner.averaged_actor), expected, current):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
        assert max(float(np.abs(g - w).max()) for g, w in
                   zip(_actor_params(learner.averaged_actor), current)) > 1e-4
    obs = rng.standard_normal(5)
    deployed = learner.numpy_actor()(obs)
    np.testing.assert_allclose(deployed, NumpyActor(learner.model, learner.averaged_actor)(obs))
    assert np.abs(deployed - NumpyActor(learner.model)(obs)).max() > 1e-6
    learner.deploy_average = False
    np.testing.assert_allclose(learner.numpy_actor()(obs), NumpyActor(learner.model)(obs))


def _experiment(tmp_path, name: str, tau: float | None, updates: str = "stacked",
                steps: int = 400) -> str:
    extra = "" if tau is None else f", hyperparameters: {{actor_average_tau: {tau}}}"
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nenv: learn\npartition: two-sac\n"
                    f"all_agents: {{preset: learn{extra}}}\n"
                    f"train: {{steps: {steps}, checkpoint_every: 400, sac_updates: {updates}}}\n"
                    "evaluation: {every: 200, episodes: 2}\n")
    return str(path)


def _train(tmp_path, name, tau, updates="stacked", steps=400) -> Trainer:
    spec, _ = load_experiment_spec(_experiment(tmp_path, name, tau, updates, steps))
    trainer = Trainer(spec, tmp_path / name, progress=False)
    trainer.train(steps)
    return trainer


def _metrics(run_dir) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def test_training_is_unchanged_and_the_current_weights_are_scored_beside_the_average(tmp_path):
    plain = _train(tmp_path, "plain", None)
    averaged = _train(tmp_path, "averaged", 0.01)
    for a, b in zip(plain.system.learners, averaged.system.learners):
        for p, q in zip(a.model.networks.parameters(), b.model.networks.parameters()):
            assert th.equal(p, q)  # the same training, bit for bit
        assert max(float((p - q).detach().abs().max()) for p, q in zip(
            b.averaged_actor.parameters(), b.model.actor.parameters())) > 1e-4
    rows_plain, rows_avg = _metrics(tmp_path / "plain"), _metrics(tmp_path / "averaged")
    assert [r["step"] for r in rows_avg] == ["0", "200", "400"]
    assert "success_rate_current_actor" not in rows_plain[0]
    for p, a in zip(rows_plain, rows_avg):
        assert a["eval_return_current_actor"] == p["eval_return"]
        assert a["success_rate_current_actor"] == p["success_rate"]
        assert a["A/critic_loss"] == p["A/critic_loss"]
    assert rows_avg[0]["eval_return"] == rows_plain[0]["eval_return"]  # no update yet
    assert rows_avg[-1]["eval_return"] != rows_plain[-1]["eval_return"]  # the average deployed
    # The learning figures of the current weights (modbot bench learn --column) are the plain
    # run's figures; a run without an average has no such column.
    current = run_figures(tmp_path / "averaged", column="success_rate_current_actor")
    reference = run_figures(tmp_path / "plain")
    for key in ("final_success", "final_return", "best_success", "first_success_step"):
        assert current[key] == reference[key], key
    with pytest.raises(UserError, match="no column success_rate_current_actor"):
        run_figures(tmp_path / "plain", column="success_rate_current_actor")


def test_stacked_and_separate_updates_average_alike(tmp_path):
    stacked = _train(tmp_path, "stacked", 0.05, "stacked", steps=300)
    separate = _train(tmp_path, "separate", 0.05, "separate", steps=300)
    for a, b in zip(stacked.system.learners, separate.system.learners):
        for p, q in zip(a.averaged_actor.parameters(), b.averaged_actor.parameters()):
            np.testing.assert_allclose(p.numpy(), q.numpy(), rtol=0, atol=1e-5)


def test_a_saved_run_deploys_the_average_resumes_it_and_exports_it(tmp_path):
    pytest.importorskip("onnxruntime", reason="onnxruntime is a test dependency (pyproject)")
    import onnxruntime as ort

    trained = _train(tmp_path, "run", 0.01)
    system, _ = system_from_run(tmp_path / "run")
    rng = np.random.default_rng(1)
    obs = system.normalizer.mean + system.normalizer.std * rng.standard_normal(
        (50, len(system.normalizer.mean)))
    previous = rng.uniform(-1, 1, (50, 8))
    expected, current = [], []
    for o, prev in zip(obs, previous):
        norm = system.normalizer(o)
        parts, now = [], []
        for slot, live in zip(system.slots, trained.system.slots):
            x = system.with_actions(slot, slot.view(norm, prev), None)
            parts.append(slot.learner.deterministic_action(x))
            want = NumpyActor(live.learner.model, live.learner.averaged_actor)(x)
            np.testing.assert_allclose(parts[-1], want, rtol=0, atol=1e-12)
            now.append(NumpyActor(live.learner.model)(x))
        expected.append(system.joint_action(parts))
        current.append(system.joint_action(now))
    expected, current = np.array(expected), np.array(current)
    assert np.abs(expected - current).max() > 1e-4  # the loaded run deploys the average

    out = tmp_path / "onnx"
    r = subprocess.run(CLI + ["export", str(tmp_path / "run"), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    session = ort.InferenceSession(str(out / "policy.onnx"))
    got = session.run(None, {"observation": obs.astype(np.float32),
                             "previous_action": previous.astype(np.float32)})[0]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)

    # Resumed from the 400-step checkpoint, the average continues where it was.
    straight = _train(tmp_path, "straight", 0.01, steps=600)
    spec, _ = load_experiment_spec(_experiment(tmp_path, "run", 0.01, steps=600))
    resumed = Trainer(spec, tmp_path / "run", resume=True, progress=False)
    for live, loaded in zip(trained.system.learners, resumed.system.learners):
        for p, q in zip(live.averaged_actor.parameters(), loaded.averaged_actor.parameters()):
            assert th.equal(p, q)
    resumed.train(600)
    for a, b in zip(straight.system.learners, resumed.system.learners):
        for p, q in zip(a.averaged_actor.parameters(), b.averaged_actor.parameters()):
            np.testing.assert_allclose(p.numpy(), q.numpy(), rtol=0, atol=1e-6)


@pytest.mark.parametrize("value", [0, 1.5, -0.1, "0.01", True, float("nan")])
def test_bad_average_weights_are_refused(value):
    with pytest.raises(UserError, match="actor_average_tau"):
        resolve_hyperparameters("sac", "learn", {"actor_average_tau": value}, "exp.yaml: agent A")


def test_ppo_refuses_the_average_naming_the_key():
    with pytest.raises(UserError, match="unknown ppo hyper-parameter 'actor_average_tau'"):
        resolve_hyperparameters("ppo", "faithful", {"actor_average_tau": 0.01}, "exp.yaml")


def test_the_current_weights_are_not_scored_twice_while_they_equal_the_average(tmp_path,
                                                                               monkeypatch):
    """Before the first update the average is the current actor: one evaluation serves both
    columns; after updates both are scored (the calls counted through the real evaluation)."""
    import modbot.train.trainer as trainer_module

    calls = []
    real = trainer_module.evaluate_system

    def counted(system, env, episodes, seed):
        calls.append(episodes)
        return real(system, env, episodes, seed)

    monkeypatch.setattr(trainer_module, "evaluate_system", counted)
    _train(tmp_path, "averaged", 0.01)
    # Steps 0 and 200 come before the first update (the buffer holds a batch of 256 first),
    # step 400 after 145 of them.
    assert len(calls) == 1 + 1 + 2
    rows = _metrics(tmp_path / "averaged")
    assert rows[0]["eval_return_current_actor"] == rows[0]["eval_return"]
    assert rows[0]["success_rate_current_actor"] == rows[0]["success_rate"]
