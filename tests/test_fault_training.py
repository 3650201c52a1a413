"""Fault-randomized training (`train.faults`, modbot/faults/randomized.py) on real MuJoCo,
Pinocchio and SB3: the per-episode draw follows its probability, weights and ramp; a run trains
under the faults, scores every evaluation nominally and faulted on the same seeds, and an
interrupted and resumed run equals the uninterrupted one; bad settings are refused before
training starts."""

from __future__ import annotations

import contextlib
import csv
import io

import numpy as np
import pytest

from modbot.cli.main import main
from modbot.envs import make_env
from modbot.errors import UserError
from modbot.faults.randomized import FaultRandomizer, train_run_with_faults
from modbot.spec.experiment import load_experiment_spec
from modbot.train.trainer import Trainer

OVERRIDES = {"train": {"steps": 400, "checkpoint_every": 200},
             "evaluation": {"every": 200, "episodes": 2}}


def test_the_draw_follows_probability_weights_and_ramp():
    env = make_env("reach")
    randomizer = FaultRandomizer(env, [("weak-joint3", 3.0), ("weak-joint5", 1.0)], 0.5)
    draws = [randomizer.draw(seed) for seed in range(2000)]
    faulted = [d for d in draws if d is not None]
    # Binomial(2000, 0.5): sd 22 around 1000; share of the first scenario 3/4, sd ~0.014.
    assert 880 < len(faulted) < 1120
    assert 0.68 < faulted.count(0) / len(faulted) < 0.82
    assert draws == [randomizer.draw(seed) for seed in range(2000)]  # a function of the seed
    never = FaultRandomizer(env, [("weak-joint3", 1.0)], 0.0)
    assert all(never.draw(seed) is None for seed in range(200))
    ramp = FaultRandomizer(env, [("weak-joint3", 1.0)], 1.0, ramp_steps=1000)
    assert all(ramp.draw(seed) is None for seed in range(200))  # step 0: probability 0
    ramp.training_step = 500
    half = sum(ramp.draw(seed) is not None for seed in range(2000))
    assert 880 < half < 1120
    ramp.training_step = 5000
    assert all(ramp.draw(seed) is not None for seed in range(200))


def test_a_faulted_episode_runs_its_scenario_and_a_nominal_one_does_not():
    env = make_env("reach")
    randomizer = FaultRandomizer(env, [("weak-joint3", 1.0)], 0.5)
    seeds = {d: next(s for s in range(100) if (randomizer.draw(s) is not None) == d)
             for d in (True, False)}
    _, info = randomizer.reset(seed=seeds[True])
    assert info["training_fault"] == "weak-joint3" and info["faults"] == ["weak_motor"]
    *_, info = randomizer.step(np.zeros(env.action_space.shape))
    assert info["training_fault"] == "weak-joint3"
    _, info = randomizer.reset(seed=seeds[False])
    assert info["training_fault"] is None and "faults" not in info
    assert float(np.min(env.unwrapped.motors.scale)) == 1.0  # the fault ended with its episode


def _rows(run):
    with (run / "metrics.csv").open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def test_fault_randomized_training_evaluates_faulted_and_resumes_exactly(tmp_path):
    faults = {"scenario": [{"name": "weak-joint3", "weight": 1}, {"name": "weak-joint5"}],
              "probability": 0.7}
    spec, _ = load_experiment_spec("reach-two-sac", {**OVERRIDES, "train": {
        **OVERRIDES["train"], "faults": faults}})
    train_run_with_faults(spec, tmp_path / "straight", resume=False, progress=False)
    first, _ = load_experiment_spec("reach-two-sac", {**OVERRIDES, "train": {
        "steps": 200, "checkpoint_every": 200, "faults": faults}})
    train_run_with_faults(first, tmp_path / "resumed", resume=False, progress=False)
    train_run_with_faults(spec, tmp_path / "resumed", resume=True, progress=False)
    rows = _rows(tmp_path / "straight")
    assert rows == _rows(tmp_path / "resumed")
    assert [r["step"] for r in rows] == ["0", "200", "400"]
    assert all(r["success_rate_faulted"] != "" and r["eval_return_faulted"] != "" for r in rows)
    # The faulted evaluation is another evaluation: every episode under a weak joint.
    assert any(r["eval_return_faulted"] != r["eval_return"] for r in rows)
    # And training itself ran under the faults: the same seed trained nominally ends elsewhere.
    nominal, _ = load_experiment_spec("reach-two-sac", OVERRIDES)
    train_run_with_faults(nominal, tmp_path / "nominal", resume=False, progress=False)
    assert _rows(tmp_path / "nominal")[-1]["eval_return"] != rows[-1]["eval_return"]
    assert "success_rate_faulted" not in _rows(tmp_path / "nominal")[-1]


def test_a_trainer_without_the_fault_envs_refuses_the_key(tmp_path):
    spec, _ = load_experiment_spec("reach-two-sac", {"train": {"faults": {"scenario": "weak-joint3"}}})
    with pytest.raises(UserError, match="key 'train.faults': fault-randomized training starts from"):
        Trainer(spec, tmp_path / "run", progress=False)


@pytest.mark.parametrize("faults, fragment", [
    ({"scenario": "weak-jiont3"}, "Did you mean 'weak-joint3'"),
    ({"scenario": "weak-joint3", "probability": 1.5}, "train.faults.probability"),
    ({"scenario": [{"name": "weak-joint3", "weight": 0}]}, "train.faults.scenario"),
    ({"scenario": "weak-joint3", "ramp_steps": -5}, "train.faults.ramp_steps"),
    ({"scenario": "NINTH"}, "unknown joint 'panda_joint9'"),
])
def test_bad_fault_training_settings_are_refused_before_training(tmp_path, faults, fragment):
    ninth = tmp_path / "ninth.yaml"
    ninth.write_text("name: ninth\nfaults:\n  - type: weak_motor\n"
                     "    params: {joint: panda_joint9, scale: 0.5}\n")
    if faults["scenario"] == "NINTH":
        faults = {**faults, "scenario": str(ninth)}
    experiment = tmp_path / "exp.yaml"
    import yaml

    experiment.write_text(yaml.safe_dump({
        "name": "x", "env": "reach", "partition": "reach-two-sac",
        "train": {"steps": 100, "checkpoint_every": 100, "faults": faults},
        "evaluation": {"every": 100, "episodes": 1}}))
    # The CLI's own main, in this process: any exception but a user error fails the test.
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["train", str(experiment), "--out", str(tmp_path / "run")])
    assert code == 2 and fragment in err.getvalue(), err.getvalue()
    assert str(experiment) in err.getvalue()  # the error names the experiment file
    assert not (tmp_path / "run" / "metrics.csv").exists()  # nothing trained
