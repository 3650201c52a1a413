"""The stacked update of N SAC agents (modbot/train/stacked_sac.py) equals SB3's own
`SAC.train()` of each agent, step by step, given the same batches and the same noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from modbot.train import sac_math
from modbot.train.learners import SacLearner
from modbot.train.stacked_sac import NotStackable, StackedSAC

# (model input size, actor input size or None, action size, split-head sizes or None) per agent
SHAPES = {
    "two-sac": [(46, None, 4, None), (46, None, 4, None)],
    "three-sac-local": [(27, None, 2, None), (27, None, 2, None), (35, None, 4, None)],
    "joint-critic": [(50, 46, 4, None), (50, 46, 4, None)],
    "split-head": [(46, None, 8, [4, 4])],
}


def _learners(shapes, layer_norm: bool, seed: int = 0) -> list[SacLearner]:
    hp = {"buffer_size": 2000, "batch_size": 64, "critic_layer_norm": layer_norm,
          "learning_rate": 1e-3}  # a larger step than usual makes any mismatch visible
    return [SacLearner(f"a{i}", obs, act, hp, seed + 1000 * i, actor_obs_dim=actor,
                       head_sizes=heads)
            for i, (obs, actor, act, heads) in enumerate(shapes)]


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


@pytest.mark.parametrize("critics", ["mlp", "layer-norm", "layer-norm-torch"])
@pytest.mark.parametrize("shapes", list(SHAPES), ids=list(SHAPES))
def test_stacked_update_equals_sb3s_separate_updates(shapes, critics, monkeypatch):
    """`layer-norm`: the critics' LayerNorm layers as compiled (modbot/train/fused_layers.c)
    where they are built; `layer-norm-torch`: as torch operations (their twin)."""
    layer_norm = critics != "mlp"
    if critics == "layer-norm-torch":
        monkeypatch.setattr(sac_math, "_FUSED", [None])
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
                th.testing.assert_close(pb[k], pa[k], atol=2e-6, rtol=1e-6,
                                        msg=f"step {step}: {k}")
    # The updates did move the weights (the comparison is not of untouched copies).
    moved = _params(reference[0])
    fresh = _params(_learners(SHAPES[shapes], layer_norm)[0])
    assert max(float((moved[k] - fresh[k]).abs().max()) for k in moved) > 1e-3


@pytest.mark.parametrize("width", [64, 37, 3])  # 37, 3: the parts past a multiple of 4 and 16
@pytest.mark.parametrize("with_grads", [True, False])
def test_fused_layer_norm_layers_equal_torch_autograd(width, with_grads):
    """relu(LayerNorm(z)·w + b) and its gradients, compiled, against torch's own layer_norm
    and autograd on the same data (an independent reference: not modbot's twin)."""
    if sac_math.fused_layers() is None:
        pytest.skip("the fused layers are not built here")
    gen = th.Generator().manual_seed(width)
    stack, rows = 3, 50
    z = th.randn(stack, rows, width, generator=gen) * 3 + 1
    w = th.randn(stack, width, generator=gen)
    b = th.randn(stack, width, generator=gen) * 0.5
    d_out = th.randn(stack, rows, width, generator=gen)
    zr, wr, br = (t.clone().requires_grad_() for t in (z, w, b))
    ref = th.stack([th.relu(th.nn.functional.layer_norm(zr[s], (width,), wr[s], br[s],
                                                          sac_math.LAYER_NORM_EPS))
                    for s in range(stack)])
    ref.backward(d_out)
    out, normed, rstd = sac_math.fused_forward(z, w, b, keep=True)
    th.testing.assert_close(out, ref.detach(), atol=2e-6, rtol=1e-5)
    assert 0.2 < float((out == 0).float().mean()) < 0.8  # the ReLU's mask is exercised
    out_only, none_normed, none_rstd = sac_math.fused_forward(z, w, b, keep=False)
    assert none_normed is None and none_rstd is None and th.equal(out_only, out)
    grads = (th.full((stack, width), 7.0), th.full((stack, width), 7.0)) if with_grads else None
    d_z = sac_math.fused_backward(d_out, out, normed, rstd, w, grads)
    th.testing.assert_close(d_z, zr.grad, atol=2e-5, rtol=1e-4)
    if with_grads:  # written over, not added to, what the buffers held
        th.testing.assert_close(grads[0], wr.grad, atol=2e-5, rtol=1e-4)
        th.testing.assert_close(grads[1], br.grad, atol=2e-5, rtol=1e-4)


def test_fused_layers_refuse_what_they_cannot_read():
    if sac_math.fused_layers() is None:
        pytest.skip("the fused layers are not built here")
    z, w = th.randn(2, 8, 16), th.randn(2, 16)
    for bad in (z.double(), z.transpose(1, 2).contiguous().transpose(1, 2)):
        with pytest.raises(ValueError, match="contiguous float32"):
            sac_math.fused_forward(bad, w, w)
    with pytest.raises(ValueError, match="contiguous float32"):
        sac_math.fused_forward(z, w[:1], w)  # one critic's affine part for two
    out, normed, rstd = sac_math.fused_forward(z, w, w)
    with pytest.raises(ValueError, match="do not match"):
        sac_math.fused_backward(z, out, normed, rstd[:1], w, None)


@pytest.mark.parametrize("shapes", ["three-sac-local", "joint-critic", "split-head"])
def test_stacked_acting_samples_each_agents_own_sb3_policy(shapes):
    """`act` is SB3's squashed-Gaussian sample, tanh(mean + std · noise), of each agent's
    current actor, with the noise from torch's generator; after updates it reads the new
    weights without a copy."""
    learners = _learners(SHAPES[shapes], layer_norm=True)
    _fill(learners, np.random.default_rng(1))
    stacked = StackedSAC([l.model for l in learners])
    stacked.train(3, copy_out=False)
    stacked.copy_out()
    rng = np.random.default_rng(2)
    inputs = [rng.normal(size=l.model.observation_space.shape[0]) for l in learners]
    th.manual_seed(7)
    got = stacked.act(inputs)
    th.manual_seed(7)
    noise = th.randn(len(learners), 1, stacked.max_act)
    for i, (learner, x) in enumerate(zip(learners, inputs)):
        a = learner.model.action_space.shape[0]
        with th.no_grad():
            mean, log_std, _ = learner.model.actor.get_action_dist_params(
                th.as_tensor(x[None], dtype=th.float32))
        want = th.tanh(mean + th.exp(log_std) * noise[i, :, :a])[0].numpy()
        assert got[i].shape == (a,)
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-5)


def test_stacked_sampling_draws_what_each_sb3_buffer_draws():
    """`sample` gathers and normalizes the batch itself; with NumPy's generator in the same
    state it gives what each agent's SB3 buffer's `sample` (sampling-time normalization of
    the observation columns only, demonstrations mixed in) gives, stacked."""
    from stable_baselines3.common.buffers import ReplayBuffer

    from modbot.train.normalizer import ObservationNormalizer
    from modbot.train.replay import ViewNormalization

    learners = _learners(SHAPES["three-sac-local"], layer_norm=False)
    _fill(learners, np.random.default_rng(1))
    rng = np.random.default_rng(3)
    norm = ObservationNormalizer(60)
    for _ in range(50):
        norm.update(rng.normal(2.0, 3.0, 60))
    for i, learner in enumerate(learners):
        size = learner.model.observation_space.shape[0]
        indices = rng.permutation(60)[: size - 2]  # the last 2 columns pass through
        learner.normalize_batches(ViewNormalization(lambda: norm, indices))
        if i != 1:  # agent 1 without demonstrations
            demo = ReplayBuffer(300, learner.model.observation_space, learner.model.action_space,
                                device="cpu")
            for _ in range(40):
                demo.add(rng.normal(size=(1, size)), rng.normal(size=(1, size)),
                         rng.uniform(-1, 1, (1, learner.model.action_space.shape[0])),
                         np.array([1.0]), np.array([False]), [{}])
            learner.set_demonstrations(demo, 0.25)
    stacked = StackedSAC([l.model for l in learners])
    for seed in range(3):
        np.random.seed(seed)
        want = stacked.stack([l.model.replay_buffer.sample(64) for l in learners])
        np.random.seed(seed)
        got = stacked.sample(64)
        for name, a, b in zip(("obs", "act", "next obs", "reward", "done"), got, want):
            th.testing.assert_close(a, b, rtol=0, atol=0, msg=name)
    assert float(got[0][:, :, :20].abs().max()) <= norm.clip  # normalized, and clipped


def test_stacked_update_refuses_what_it_does_not_compute():
    a = SacLearner("a", 10, 2, {"buffer_size": 100}, 0)
    b = SacLearner("b", 10, 2, {"buffer_size": 100, "gamma": 0.9}, 1)
    with pytest.raises(NotStackable, match="gamma"):
        StackedSAC([a.model, b.model])
    c = SacLearner("c", 10, 2, {"buffer_size": 100, "critic_layer_norm": True}, 2)
    with pytest.raises(NotStackable, match="critic_layer_norm"):
        StackedSAC([a.model, c.model])
    d = SacLearner("d", 10, 2, {"buffer_size": 100, "ent_coef": 0.1}, 3)
    with pytest.raises(NotStackable, match="entropy coefficient"):
        StackedSAC([d.model])


def test_a_stacked_optimizer_state_of_the_earlier_format_loads_into_the_flat_adam():
    """Format 1 (torch.optim.Adam state dicts, written before the update was written out)
    holds the same moments per parameter, in the flat buffers' order."""
    learners = _learners(SHAPES["two-sac"], layer_norm=True)
    _fill(learners, np.random.default_rng(1))
    stacked = StackedSAC([l.model for l in learners])
    stacked.train(3)
    state = stacked.optimizer_state()
    params = stacked.critic_params
    sizes = [p.numel() for p in params]
    exp_avg = th.split(state["critic"]["exp_avg"], sizes)
    exp_avg_sq = th.split(state["critic"]["exp_avg_sq"], sizes)
    old = {k: state[k] for k in ("actor", "alpha")}
    old["critic"] = {"state": {j: {"step": th.tensor(3.0), "exp_avg": m.view(p.shape),
                                   "exp_avg_sq": v.view(p.shape)}
                               for j, (p, m, v) in enumerate(zip(params, exp_avg, exp_avg_sq))},
                     "param_groups": []}
    for key in ("actor", "alpha"):
        views = getattr(stacked, f"{key}_opt").params.views
        parts = [th.split(state[key][f], [v.numel() for v in views]) for f in ("exp_avg", "exp_avg_sq")]
        old[key] = {"state": {j: {"step": th.tensor(3.0), "exp_avg": parts[0][j],
                                  "exp_avg_sq": parts[1][j]} for j in range(len(views))},
                    "param_groups": []}
    fresh = StackedSAC([l.model for l in _learners(SHAPES["two-sac"], layer_norm=True)])
    fresh.load_optimizer_state(old)
    for key in ("actor", "critic", "alpha"):
        th.testing.assert_close(getattr(fresh, f"{key}_opt").exp_avg_sq, state[key]["exp_avg_sq"],
                                rtol=0, atol=0)
        assert getattr(fresh, f"{key}_opt").steps == 3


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
    step_before = int(saved["critic"]["steps"])
    assert step_before > 0
    assert resumed._stacked.critic_opt.steps == step_before + 200  # continued, not restarted


def test_stacked_updates_refuse_ppo_with_a_clear_error(tmp_path):
    from modbot.errors import UserError
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    path = tmp_path / "exp.yaml"
    path.write_text("name: s\nenv: default\npartition: sac-ppo\n"
                    "train: {steps: 100, checkpoint_every: 100, sac_updates: stacked}\n"
                    "evaluation: {every: 100, episodes: 1}\n")
    spec, _ = load_experiment_spec(str(path))
    with pytest.raises(UserError, match=r"key 'train.sac_updates' \(stacked\): every learner must be SAC"):
        Trainer(spec, tmp_path / "run", progress=False)
