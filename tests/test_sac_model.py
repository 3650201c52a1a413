"""modbot's own SAC agent (modbot/train/sac_model.py, its update modbot/train/stacked_sac.py):
its checkpoint file of plain arrays resumes bit for bit, checkpoints of modbot before its own SAC
(SB3 zips) still load and act as SB3's own SAC does with their weights, and what it does not
do is refused by name. Its update against SB3's `SAC.train()`: tests/test_stacked_sac.py."""

from __future__ import annotations

import io
import shutil
import zipfile

import numpy as np
import pytest
import torch as th
from sb3_reference import reference_sac

from modbot.errors import UserError
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.train.learners import SacLearner
from modbot.train.runs import latest_checkpoint

HP = {"buffer_size": 500, "batch_size": 32, "learning_starts": 0, "critic_layer_norm": True,
      "learning_rate": 1e-3, "actor_average_tau": 0.05}


def _step(learner: SacLearner, rng: np.random.Generator, step: int) -> None:
    obs = rng.normal(size=learner.model.obs_dim).astype(np.float32)
    action = learner.act(obs, step)
    learner.store(obs, action, float(rng.normal()), obs + 0.1, False, step % 40 == 39)
    learner.after_step(step + 1, obs, False)


def _arrays(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k].copy() for k in data.files}


def test_an_agent_alone_resumes_bit_for_bit_from_its_plain_array_file(tmp_path):
    """Weights, targets, temperature, averaged actor, Adam moments and buffer in `<agent>.sac.npz`
    and `<agent>.replay.npz`: a learner loaded from them and driven on goes exactly where the
    saved one goes."""
    rng = np.random.default_rng(0)
    first = SacLearner("a", 12, 3, HP, seed=5)
    for step in range(60):
        _step(first, rng, step)
    first.save(tmp_path, with_buffer=True)
    saved = _arrays(tmp_path / "a.sac.npz")
    assert {"log_ent_coef", "n_updates", "adam/critic/exp_avg"} <= set(saved)
    assert any(k.startswith("average/") for k in saved)
    assert int(saved["n_updates"]) == 60 - 31  # from the step the buffer holds a batch of 32
    second = SacLearner("a", 12, 3, HP, seed=99)  # other initial weights: all must be loaded
    second.load(tmp_path, with_buffer=True)
    state = (th.get_rng_state(), np.random.get_state())
    for learner in (first, second):  # the same draws for both continuations
        th.set_rng_state(state[0])
        np.random.set_state(state[1])
        cont = np.random.default_rng(1)
        for step in range(60, 90):
            _step(learner, cont, step)
    a, b = first.model.networks.state_dict(), second.model.networks.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a)
    assert th.equal(first.model.log_ent_coef, second.model.log_ent_coef)
    for p, q in zip(first.averaged_actor.parameters(), second.averaged_actor.parameters()):
        assert th.equal(p, q)
    assert second.model.n_updates == first.model.n_updates == 59


def test_an_sb3_checkpoint_of_modbot_before_its_own_sac_loads_and_acts_as_sb3s_sac():
    """The shipped grasp example is SB3 zips (modbot 0.1): its weights load by their SB3 names,
    and the agents act as SB3's own SAC holding the same weights (read here with torch alone)."""
    folder = latest_checkpoint(PACKAGE_EXAMPLES / "grasp-two-sac")
    learner = SacLearner("A", 46, 4, {"buffer_size": 10, "critic_layer_norm": True}, seed=0)
    learner.load(folder, with_buffer=False)
    with zipfile.ZipFile(folder / "A.zip") as z:
        policy = th.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    reference = reference_sac(46, 4, {"buffer_size": 10, "critic_layer_norm": True}, 0)
    reference.policy.load_state_dict(policy)
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs = rng.normal(size=46).astype(np.float32)
        expected, _ = reference.predict(obs, deterministic=True)
        np.testing.assert_allclose(learner.deterministic_action(obs), expected, atol=1e-5)
    assert learner.model.n_updates > 0


def test_resuming_a_run_of_modbot_before_its_own_sac_names_its_version(tmp_path):
    from modbot.cli.main import main

    run = tmp_path / "run"
    shutil.copytree(PACKAGE_EXAMPLES / "reach-two-sac", run)
    err = io.StringIO()
    import contextlib

    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["train", "reach-two-sac", "--out", str(run), "--resume", "--steps",
                     "20100"])
    assert code == 2 and "Traceback" not in err.getvalue()
    assert "modbot 0.1.0" in err.getvalue() and "before modbot's own SAC" in err.getvalue()


def test_what_modbots_sac_does_not_do_is_refused_by_name():
    with pytest.raises(UserError, match="use_sde: modbot's SAC has no state-dependent"):
        SacLearner("a", 4, 2, {"buffer_size": 10, "use_sde": True}, seed=0)


def test_a_policy_copy_keeps_the_agents_and_leaves_out_what_only_a_resume_needs(
        reach_run_200_steps, tmp_path):
    """modbot.train.runs.copy_policy (shipped examples, study policy folders): the SAC agents'
    files and the normalizer, not the replay buffers or the stacked update's Adam moments."""
    from modbot.train.runs import copy_policy, system_from_run

    dest = copy_policy(reach_run_200_steps, tmp_path / "copy")
    names = {p.name for p in latest_checkpoint(dest).iterdir()}
    assert {"A.sac.npz", "B.sac.npz", "normalizer.npz", "manifest.json"} <= names
    assert not any(n.endswith(".replay.npz") for n in names)
    assert "stacked_sac_optimizers.npz" in {
        p.name for p in latest_checkpoint(reach_run_200_steps).iterdir()}
    assert "stacked_sac_optimizers.npz" not in names
    system, _ = system_from_run(dest)  # and it loads
    assert [l.name for l in system.learners] == ["A", "B"]
