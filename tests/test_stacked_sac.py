"""The update of N of modbot's SAC agents (modbot/train/stacked_sac.py, N = 1 included) equals
SB3's own `SAC.train()` of each agent, step by step, given the same batches and the same noise;
SB3's SAC in modbot's shapes is tests/sb3_reference.py."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_reference import reference_sac, sb3_params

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


def _hp(layer_norm: bool, **extra) -> dict:
    # a larger step than usual makes any mismatch visible
    return {"buffer_size": 2000, "batch_size": 64, "critic_layer_norm": layer_norm,
            "learning_rate": 1e-3, **extra}


def _learners(shapes, layer_norm: bool, seed: int = 0, **extra) -> list[SacLearner]:
    return [SacLearner(f"a{i}", obs, act, _hp(layer_norm, **extra), seed + 1000 * i,
                       actor_obs_dim=actor, head_sizes=heads)
            for i, (obs, actor, act, heads) in enumerate(shapes)]


def _references(shapes, layer_norm: bool, seed: int = 0, **extra) -> list:
    """SB3's SAC per agent, from the same seeds."""
    return [reference_sac(obs, act, _hp(layer_norm, **extra), seed + 1000 * i,
                          head_sizes=heads, actor_obs_dim=actor)
            for i, (obs, actor, act, heads) in enumerate(shapes)]


def _fill(learners, rng: np.random.Generator) -> None:
    """The same 500 transitions into each agent's buffer (a SacLearner's or an SB3 model's)."""
    for learner in learners:
        buf = (learner.model if hasattr(learner, "model") else learner).replay_buffer
        n, shape = 500, buf.observations.shape[2:]
        buf.observations[:n] = rng.normal(0, 1, (n, 1, *shape))
        buf.next_observations[:n] = rng.normal(0, 1, (n, 1, *shape))
        buf.actions[:n] = rng.uniform(-1, 1, (n, 1, buf.actions.shape[2]))
        buf.rewards[:n] = rng.normal(1, 1, (n, 1))
        buf.dones[:n] = rng.random((n, 1)) < 0.05
        buf.pos = n


def _params(learner: SacLearner) -> dict[str, th.Tensor]:
    out = {k: v.detach().clone() for k, v in learner.model.networks.state_dict().items()}
    out["log_ent_coef"] = learner.model.log_ent_coef.detach().clone()
    return out


def _assert_adam_close(ours: th.Tensor, sb3: th.Tensor, lr: float, what: str) -> None:
    """Equal to 2e-6 (+1e-6 relative), but for at most 1 entry in 1000 within `lr` (the
    steps so far): where a gradient entry is a sum that cancels to near Adam's ε (1e-8), say
    7.2e-9 against 7.6e-9 after float rounding in another order, Adam's first step g/(|g| + ε)
    turns that rounding into a fraction of a whole step, which then stays. A wrong gradient
    moves whole rows and columns, far past both bounds."""
    close = (ours - sb3).abs() <= 2e-6 + 1e-6 * sb3.abs()
    assert float((~close).float().mean()) <= 1e-3, f"{what}: {int((~close).sum())} entries off"
    th.testing.assert_close(ours, sb3, atol=lr, rtol=0, msg=what)


VARIANTS = {"mlp": {}, "layer-norm": {}, "layer-norm-torch": {},
            "fixed-temperature": {"ent_coef": 0.2},
            "target-every-2": {"target_update_interval": 2, "gradient_steps": 2},
            "clamped-target": {"target_q_clamp": 0.5}}


@pytest.mark.parametrize("critics", list(VARIANTS))
@pytest.mark.parametrize("shapes", list(SHAPES), ids=list(SHAPES))
def test_stacked_update_equals_sb3s_separate_updates(shapes, critics, monkeypatch):
    """`layer-norm`: the critics' LayerNorm layers as compiled (modbot/train/fused_layers.c)
    where they are built; `layer-norm-torch`: as torch operations (their twin). The rest: the
    settings the update handles itself (a fixed temperature, a target update every other
    step, the original code's clamped target)."""
    layer_norm = critics.startswith("layer-norm")
    if critics == "layer-norm-torch":
        monkeypatch.setattr(sac_math, "_FUSED", [None])
    extra = VARIANTS[critics]
    reference = _references(SHAPES[shapes], layer_norm, **extra)
    stacked_learners = _learners(SHAPES[shapes], layer_norm, **extra)
    for a, b in zip(reference, stacked_learners):  # SB3's initial weights, from the same seed
        pa, pb = sb3_params(a), _params(b)
        assert list(pa) == list(pb)
        for k, v in pa.items():
            th.testing.assert_close(pb[k], v, rtol=0, atol=0)
    _fill(reference, np.random.default_rng(1))
    _fill(stacked_learners, np.random.default_rng(1))
    stacked = StackedSAC([l.model for l in stacked_learners])
    batch = reference[0].batch_size
    steps = extra.get("gradient_steps", 1)
    for step in range(6):
        samples, noises = [[] for _ in range(steps)], [[] for _ in range(steps)]
        for i, model in enumerate(reference):
            seed = 100 * step + i
            np.random.seed(seed)  # SB3 samples with NumPy's global generator
            th.manual_seed(seed)  # and draws the actor's noise from torch's
            model.train(gradient_steps=steps, batch_size=batch)
            np.random.seed(seed)
            th.manual_seed(seed)
            a = model.action_space.shape[0]
            for k in range(steps):  # SB3's draws, in SB3's order
                samples[k].append(model.replay_buffer.sample(batch))
                noises[k].append((th.randn(batch, a), th.randn(batch, a)))
        batches, noise_list = [], []
        for k in range(steps):
            noise = th.zeros(len(reference), 2 * batch, stacked.max_act)
            for i, (first, second) in enumerate(noises[k]):
                noise[i, :batch, : first.shape[1]] = first
                noise[i, batch:, : first.shape[1]] = second
            batches.append(stacked.stack(samples[k]))
            noise_list.append(noise)
        stacked.train(steps, batches=batches, noises=noise_list)
        for a, b in zip(reference, stacked_learners):
            pa, pb = sb3_params(a), _params(b)
            for k in pa:
                _assert_adam_close(pb[k], pa[k], lr=1e-3 * steps * (step + 1),
                                   what=f"step {step}: {k}")
            assert b.model.n_updates == a._n_updates
    # The updates did move the weights (the comparison is not of untouched copies).
    moved = sb3_params(reference[0])
    fresh = _params(_learners(SHAPES[shapes], layer_norm, **extra)[0])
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
    # The preceding Linear layer's bias, added in place: the same layer of z − 1 + 1.
    shifted, ones = z - 1.0, th.ones(stack, width)
    out_lb, _, _ = sac_math.fused_forward(shifted, w, b, keep=True, linear_bias=ones)
    th.testing.assert_close(out_lb, ref.detach(), atol=2e-5, rtol=1e-4)
    th.testing.assert_close(shifted, z, atol=1e-6, rtol=0)  # z + bias, left in z
    assert 0.2 < float((out == 0).float().mean()) < 0.8  # the ReLU's mask is exercised
    out_only, none_normed, none_rstd = sac_math.fused_forward(z, w, b, keep=False)
    assert none_normed is None and none_rstd is None and th.equal(out_only, out)
    grads = (th.full((stack, width), 7.0), th.full((stack, width), 7.0)) if with_grads else None
    d_z = sac_math.fused_backward(d_out, out, normed, rstd, w, grads)
    th.testing.assert_close(d_z, zr.grad, atol=2e-5, rtol=1e-4)
    if with_grads:  # written over, not added to, what the buffers held
        th.testing.assert_close(grads[0], wr.grad, atol=2e-5, rtol=1e-4)
        th.testing.assert_close(grads[1], br.grad, atol=2e-5, rtol=1e-4)


def test_flat_adam_equals_torchs_adam_bit_for_bit():
    """FlatAdam against torch.optim.Adam on the same gradients (an independent reference),
    bit for bit: 40 steps, 1,003 values (not a multiple of any vector width), gradients of
    changing scale. (A run from a seed equals the SB3-era run only while this holds.)"""
    gen = th.Generator().manual_seed(3)
    start = th.randn(1003, generator=gen)
    reference = start.clone().requires_grad_()
    torch_adam = th.optim.Adam([reference], lr=3e-4, betas=(0.9, 0.999), eps=1e-8)
    flat = sac_math.FlatBuffer([(1003,)])
    flat.flat.copy_(start)
    adam = sac_math.FlatAdam(flat, lr=3e-4, betas=(0.9, 0.999), eps=1e-8)
    for step in range(40):
        grad = th.randn(1003, generator=gen) * 10.0 ** (step % 5 - 2)
        reference.grad = grad.clone()
        torch_adam.step()
        adam.grads.flat.copy_(grad)
        adam.step()
    moved = float((reference.detach() - start).abs().max())
    assert moved > 1e-3  # the steps did move the values
    assert th.equal(flat.flat, reference.detach())
    assert th.equal(adam.exp_avg_sq, torch_adam.state[reference]["exp_avg_sq"])


@pytest.mark.parametrize("clamp", [None, 0.5])
def test_compiled_targets_and_squash_backward_equal_their_torch_twins_bit_for_bit(clamp,
                                                                                  monkeypatch):
    """The bootstrapped target (with the clamp of the original code or without) and the
    squashed Gaussian's backward, compiled, give exactly their torch twins' numbers (a run from
    a seed stays the SB3-era run)."""
    if sac_math.fused_layers() is None:
        pytest.skip("the fused layers are not built here")
    gen = th.Generator().manual_seed(5)
    n, b, a = 3, 64, 5
    next_q = th.randn(2 * n, b, 1, generator=gen)
    log_prob = th.randn(n, 2 * b, 1, generator=gen)
    ent, rew = th.rand(n, 1, 1, generator=gen), th.randn(n, b, 1, generator=gen)
    done = (th.rand(n, b, 1, generator=gen) < 0.2).float()
    q = th.randn(2 * n, b, 1, generator=gen)
    args = (next_q, log_prob[:, b:], ent, rew, done, q, 0.99, clamp)
    raw = th.randn(n, 2 * b, a, generator=gen) * 12  # past both ends of the log-std clamp
    pi = sac_math.ActorPass(inputs=[], log_std_raw=raw, std=th.rand(n, 2 * b, a, generator=gen),
                            action=th.rand(n, 2 * b, a, generator=gen) * 2 - 1,
                            log_prob=log_prob)
    mask = th.ones(n, 1, a)
    mask[0, 0, 3:] = 0.0  # an agent with fewer actions
    noise = th.randn(n, 2 * b, a, generator=gen) * mask
    squash = (pi, slice(0, b), noise[:, :b], th.randn(n, b, a, generator=gen),
              ent / b, mask)
    compiled = sac_math.critic_targets(*args), sac_math._squash_backward(*squash)
    monkeypatch.setattr(sac_math, "_FUSED", [None])
    twin = sac_math.critic_targets(*args), sac_math._squash_backward(*squash)
    for got, want in zip((*compiled[0], *compiled[1]), (*twin[0], *twin[1])):
        assert got.shape == want.shape and th.equal(got, want)
    outside = ((raw[:, :b] < sac_math.LOG_STD_MIN) | (raw[:, :b] > sac_math.LOG_STD_MAX)) & (mask > 0)
    assert outside.float().mean() > 0.1  # the clamp's zero gradient is exercised ...
    assert bool((compiled[1][1][outside] == 0).all())  # ... and holds there
    assert bool((compiled[1][1][~outside & (mask > 0)] != 0).all())  # not elsewhere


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
    current actor (SB3's actor holding the same weights), with the noise from torch's
    generator; after updates it reads the new weights without a copy."""
    learners = _learners(SHAPES[shapes], layer_norm=True)
    references = _references(SHAPES[shapes], layer_norm=True)
    _fill(learners, np.random.default_rng(1))
    stacked = StackedSAC([l.model for l in learners])
    stacked.train(3, copy_out=False)
    stacked.copy_out()
    for learner, reference in zip(learners, references):
        reference.policy.load_state_dict(learner.model.networks.state_dict())
    rng = np.random.default_rng(2)
    inputs = [rng.normal(size=l.model.obs_dim) for l in learners]
    th.manual_seed(7)
    got = stacked.act(inputs)
    th.manual_seed(7)
    noise = th.randn(len(learners), 1, stacked.max_act)
    for i, (reference, x) in enumerate(zip(references, inputs)):
        a = reference.action_space.shape[0]
        with th.no_grad():
            mean, log_std, _ = reference.actor.get_action_dist_params(
                th.as_tensor(x[None], dtype=th.float32))
        want = th.tanh(mean + th.exp(log_std) * noise[i, :, :a])[0].numpy()
        assert got[i].shape == (a,)
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-5)


def test_stacked_sampling_draws_what_each_sb3_buffer_draws():
    """`sample` gathers and normalizes the batch itself; with NumPy's generator in the same
    state it gives what SB3's buffers' `sample` gives for the same transitions, stacked
    (sampling-time normalization of the observation columns only, as SB3's VecNormalize hook
    applies it, and the demonstrations' share drawn from their own SB3 buffer)."""
    from stable_baselines3.common.buffers import ReplayBuffer as SB3Buffer
    from stable_baselines3.common.type_aliases import ReplayBufferSamples

    from modbot.train.normalizer import ObservationNormalizer
    from modbot.train.replay import ReplayBuffer, ViewNormalization

    class AsVecNormalize:  # what SB3's sample(env=...) calls
        def __init__(self, view):
            self.normalize_obs, self.normalize_reward = view.normalize_obs, lambda r: r

    def sb3_copy(buf, obs_dim, act_dim):
        out = SB3Buffer(buf.buffer_size, gym.spaces.Box(-np.inf, np.inf, (obs_dim,)),
                        gym.spaces.Box(-1, 1, (act_dim,)), device="cpu")
        for f in ("observations", "next_observations", "actions", "rewards", "dones",
                  "timeouts"):
            getattr(out, f)[:] = getattr(buf, f)
        out.pos, out.full = buf.pos, buf.full
        return out

    def sb3_sample(learner, batch):
        buf, m = learner.model.replay_buffer, learner.model
        env = AsVecNormalize(buf.normalization)
        n_demo = buf.demo_count(batch)
        online = sb3_copy(buf, m.obs_dim, m.act_dim).sample(batch - n_demo, env=env)
        if n_demo == 0:
            return online
        demo = sb3_copy(buf.demonstrations, m.obs_dim, m.act_dim).sample(n_demo, env=env)
        return ReplayBufferSamples(*(None if a is None else th.cat([a, b])
                                     for a, b in zip(online, demo)))

    learners = _learners(SHAPES["three-sac-local"], layer_norm=False)
    _fill(learners, np.random.default_rng(1))
    rng = np.random.default_rng(3)
    norm = ObservationNormalizer(60)
    for _ in range(50):
        norm.update(rng.normal(2.0, 3.0, 60))
    for i, learner in enumerate(learners):
        size, act = learner.model.obs_dim, learner.model.act_dim
        indices = rng.permutation(60)[: size - 2]  # the last 2 columns pass through
        learner.normalize_batches(ViewNormalization(lambda: norm, indices))
        if i != 1:  # agent 1 without demonstrations
            demo = ReplayBuffer(300, size, act)
            for _ in range(40):
                demo.add(rng.normal(size=size), rng.normal(size=size),
                         rng.uniform(-1, 1, act), 1.0, False, False)
            learner.set_demonstrations(demo, 0.25)
    stacked = StackedSAC([l.model for l in learners])
    for seed in range(3):
        np.random.seed(seed)
        want = stacked.stack([sb3_sample(l, 64) for l in learners])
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
        StackedSAC([a.model, d.model])  # a learned temperature beside a fixed one
    StackedSAC([d.model])  # alone, a fixed temperature is its own update's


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
    """`train.sac_updates: stacked` in a real run: every agent's model holds the updated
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
    with np.load(ckpt / STACKED_STATE, allow_pickle=False) as saved:  # plain arrays
        step_before = int(saved["critic/steps"])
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


def test_compiled_batch_gather_and_normalization_equal_their_numpy_twin_bit_for_bit(monkeypatch):
    """The stacked batch gathered from the replay buffers and the demonstrations and normalized
    by the compiled passes holds exactly the numbers of the NumPy twin (a run from a seed stays
    the same run): agents of different widths, a full ring buffer, a clip that bites, a NaN."""
    if sac_math.fused_layers() is None:
        pytest.skip("the fused layers are not built here")
    from modbot.train.normalizer import ObservationNormalizer
    from modbot.train.replay import ReplayBuffer, ViewNormalization

    shapes = SHAPES["three-sac-local"]
    learners = _learners(shapes, layer_norm=True)
    rng = np.random.default_rng(3)
    _fill(learners, rng)
    first = learners[0].model.replay_buffer
    first.full, first.pos = True, 7  # a ring buffer that has wrapped: every row is sampled
    first.timeouts[:] = rng.random(first.timeouts.shape) < 0.3
    norm = ObservationNormalizer(60)
    for x in rng.normal(0.5, 2.0, (40, 60)):
        norm.update(x)
    for i, learner in enumerate(learners):
        obs_dim = shapes[i][0]
        demos = ReplayBuffer(300, obs_dim, shapes[i][2])
        demos.observations[:] = rng.normal(0, 30, demos.observations.shape)  # past the clip
        demos.next_observations[:] = rng.normal(0, 1, demos.observations.shape)
        demos.rewards[:] = rng.normal(0, 1, demos.rewards.shape)
        demos.dones[:] = 1.0
        demos.full = True
        learner.set_demonstrations(demos, 0.25)
        learner.normalize_batches(ViewNormalization(lambda: norm, np.arange(i, i + obs_dim - 2)))
    learners[2].model.replay_buffer.observations[3, 0, 5] = np.nan
    stacked = StackedSAC([l.model for l in learners])
    from modbot.train.stacked_sac import _gatherable
    for (obs_dim, _, act_dim, _), learner in zip(shapes, learners):  # the compiled path runs
        buf = learner.model.replay_buffer
        assert _gatherable(buf, obs_dim, act_dim) and _gatherable(buf.demonstrations, obs_dim,
                                                                  act_dim)

    def draw():
        np.random.seed(11)
        return [t.clone() for _ in range(3) for t in stacked.sample(64)]

    compiled = draw()
    monkeypatch.setattr(sac_math, "_FUSED", [None])
    twin = draw()
    for got, want in zip(compiled, twin):
        assert got.shape == want.shape and th.equal(got.nan_to_num(7.0), want.nan_to_num(7.0))
        assert th.equal(got.isnan(), want.isnan())
    normalized = compiled[0][0, :, : shapes[0][0] - 2]  # agent 0's normalized columns
    assert float(normalized.abs().max()) == norm.clip  # the clip was reached ...
    assert bool(compiled[4].eq(0).any() and compiled[4].eq(1).any())  # ... dones and timeouts
    with pytest.raises(ValueError, match="batch_size is 64"):  # never past the batch arrays
        stacked.sample(128)


def test_compiled_batch_gather_refuses_rows_outside_the_buffer():
    fused = sac_math.fused_layers()
    if fused is None:
        pytest.skip("the fused layers are not built here")
    from modbot.train.replay import ReplayBuffer

    buf = ReplayBuffer(10, 3, 2)
    dst = np.zeros((4, 3), dtype=np.float32)
    small = np.zeros(4, dtype=np.float32)
    for bad in (10, -1):
        rows = np.array([0, 1, bad, 2], dtype=np.int64)
        with pytest.raises(IndexError, match="outside the buffer's 10 rows"):
            fused.gather_transitions(4, 10, 3, 2, 3, 2, rows.ctypes.data, *buf.addresses(),
                                     dst.ctypes.data, dst.ctypes.data, dst.ctypes.data,
                                     small.ctypes.data, small.ctypes.data)
