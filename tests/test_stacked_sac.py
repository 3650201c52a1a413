"""The stacked update of N SAC agents (modbot/train/stacked_sac.py) equals SB3's own
`SAC.train()` of each agent, step by step, given the same batches and the same noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from modbot.train.learners import SacLearner
from modbot.train.stacked_sac import NotStackable, StackedSAC

# (model input size, actor input size or None, action size) per agent
SHAPES = {
    "two-sac": [(46, None, 4), (46, None, 4)],
    "three-sac-local": [(27, None, 2), (27, None, 2), (35, None, 4)],
    "joint-critic": [(50, 46, 4), (50, 46, 4)],
}


def _learners(shapes, layer_norm: bool, seed: int = 0) -> list[SacLearner]:
    hp = {"buffer_size": 2000, "batch_size": 64, "critic_layer_norm": layer_norm,
          "learning_rate": 1e-3}  # a larger step than usual makes any mismatch visible
    return [SacLearner(f"a{i}", obs, act, hp, seed + 1000 * i, actor_obs_dim=actor)
            for i, (obs, actor, act) in enumerate(shapes)]


def _fill(learners, rng: np.random.Generator) -> None:
    for learner in learners:
        buf = learner.model.replay_buffer
        n, shape = 500, buf.observations.shape[2:]
        buf.observations[:n] = rng.normal(0, 1, (n, 1, *shape))
        buf.next_observations[:n] = rng.normal(0, 1, (n, 1, *shape))
        buf.actions[:n] = rng.uniform(-1, 1, (n, 1, buf.actions.shape[2]))
        buf.rewards[:n] = rng.normal(1, 1, (n, 1))
        buf.dones[:n] = rng.random((n, 1)) < 0.05
        buf.pos = n


def _params(learner: SacLearner) -> dict[str, th.Tensor]:
    out = {k: v.detach().clone() for k, v in learner.model.policy.state_dict().items()}
    out["log_ent_coef"] = learner.model.log_ent_coef.detach().clone()
    return out


@pytest.mark.parametrize("layer_norm", [False, True], ids=["mlp", "layer-norm"])
@pytest.mark.parametrize("shapes", list(SHAPES), ids=list(SHAPES))
def test_stacked_update_equals_sb3s_separate_updates(shapes, layer_norm):
    reference = _learners(SHAPES[shapes], layer_norm)
    stacked_learners = _learners(SHAPES[shapes], layer_norm)
    for a, b in zip(reference, stacked_learners):  # the same initial weights
        for k, v in _params(a).items():
            th.testing.assert_close(v, _params(b)[k])
    _fill(reference, np.random.default_rng(1))
    _fill(stacked_learners, np.random.default_rng(1))
    stacked = StackedSAC([l.model for l in stacked_learners])
    batch = reference[0].model.batch_size
    for step in range(6):
        samples, noises = [], []
        for i, learner in enumerate(reference):
            seed = 100 * step + i
            np.random.seed(seed)  # SB3 samples with NumPy's global generator
            th.manual_seed(seed)  # and draws the actor's noise from torch's
            learner.model.train(gradient_steps=1, batch_size=batch)
            np.random.seed(seed)
            samples.append(stacked_learners[i].model.replay_buffer.sample(batch))
            th.manual_seed(seed)
            a = learner.model.action_space.shape[0]
            noises.append((th.randn(batch, a), th.randn(batch, a)))
        noise = th.zeros(len(reference), 2 * batch, stacked.max_act)
        for i, (first, second) in enumerate(noises):
            noise[i, :batch, : first.shape[1]] = first
            noise[i, batch:, : first.shape[1]] = second
        stacked.train(1, batches=[stacked.stack(samples)], noises=[noise])
        for a, b in zip(reference, stacked_learners):
            pa, pb = _params(a), _params(b)
            assert list(pa) == list(pb)
            for k in pa:
                th.testing.assert_close(pb[k], pa[k], atol=2e-5, rtol=1e-4,
                                        msg=f"step {step}: {k}")
    # The updates did move the weights (the comparison is not of untouched copies).
    moved = _params(reference[0])
    fresh = _params(_learners(SHAPES[shapes], layer_norm)[0])
    assert max(float((moved[k] - fresh[k]).abs().max()) for k in moved) > 1e-3


def test_stacked_update_refuses_what_it_does_not_compute():
    a = SacLearner("a", 10, 2, {"buffer_size": 100}, 0)
    b = SacLearner("b", 10, 2, {"buffer_size": 100, "gamma": 0.9}, 1)
    with pytest.raises(NotStackable, match="gamma"):
        StackedSAC([a.model, b.model])
    c = SacLearner("c", 10, 2, {"buffer_size": 100, "critic_layer_norm": True}, 2)
    with pytest.raises(NotStackable, match="critic_layer_norm"):
        StackedSAC([a.model, c.model])
    split = SacLearner("s", 10, 4, {"buffer_size": 100}, 0, head_sizes=[2, 2])
    with pytest.raises(NotStackable, match="split heads"):
        StackedSAC([split.model])


def test_training_with_stacked_updates_trains_every_agent_and_resumes(tmp_path):
    """`train.sac_updates: stacked` in a real run: every agent's SB3 model holds the updated
    weights (what acting, saving and evaluation read), and a resumed run restores Adam's state."""
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import STACKED_STATE, Trainer

    path = tmp_path / "exp.yaml"
    path.write_text("name: s\nenv: learn\npartition: three-sac\nall_agents: {preset: learn}\n"
                    "train: {steps: 400, checkpoint_every: 400, sac_updates: stacked}\n"
                    "evaluation: {every: 400, episodes: 1}\n")
    spec, _ = load_experiment_spec(str(path))
    trainer = Trainer(spec, tmp_path / "run", progress=False)
    before = [_params(s.learner) for s in trainer.system.slots]
    trainer.train(400)
    assert trainer._stacked is not None
    for slot, init in zip(trainer.system.slots, before):
        now = _params(slot.learner)
        assert max(float((now[k] - init[k]).abs().max()) for k in now) > 1e-3
        assert {"actor_loss", "critic_loss", "ent_coef"} <= set(slot.learner.losses)
        assert np.isfinite(list(slot.learner.losses.values())).all()
    ckpt = tmp_path / "run" / "checkpoints" / "step_0000000400"
    assert (ckpt / STACKED_STATE).is_file()
    spec2, _ = load_experiment_spec(str(path), {"train": {"steps": 600}})
    resumed = Trainer(spec2, tmp_path / "run", resume=True, progress=False)
    resumed.train(600)
    saved = th.load(ckpt / STACKED_STATE, weights_only=True)
    step_before = saved["critic"]["state"][0]["step"]
    assert float(resumed._stacked.critic_opt.state_dict()["state"][0]["step"]) == \
        float(step_before) + 200  # Adam's step count continued, it did not restart


def test_stacked_updates_refuse_ppo_with_a_clear_error(tmp_path):
    from modbot.errors import UserError
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    path = tmp_path / "exp.yaml"
    path.write_text("name: s\nenv: default\npartition: sac-ppo\n"
                    "train: {steps: 100, checkpoint_every: 100, sac_updates: stacked}\n"
                    "evaluation: {every: 100, episodes: 1}\n")
    spec, _ = load_experiment_spec(str(path))
    with pytest.raises(UserError, match="sac_updates: stacked: every learner must be SAC"):
        Trainer(spec, tmp_path / "run", progress=False)
