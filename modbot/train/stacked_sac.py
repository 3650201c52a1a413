"""Training stage: N independent SAC learners updated as one batch.

SB3's `SAC.train` is the reference; this computes the same update for every agent at once.
Each agent's layers are stacked along a leading agent axis (padded to the largest input and
action size) and every layer runs as one batched matmul, so one update of N small networks
costs about what one SB3 update costs: the time goes to per-operation overhead, not arithmetic
(2×64 networks at batch 256). Agent i's losses depend only on agent i's parameters, and Adam is
elementwise, so the stacked update is the N separate updates; padded weights see zero inputs,
get zero gradients and stay zero. `tests/test_stacked_sac.py` checks the result against SB3's
own `train()` step by step, with the same batches and the same Gaussian noise.

The SB3 models stay the agents' public face (acting, saving, loading, inference): the stacked
parameters are copied out into them after each update and in from them after a load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch as th
import torch.nn.functional as F
from torch import nn

from modbot.train.sb3_private import set_update_count, update_count

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's Actor clamps log-std to this range
SQUASH_EPS = 1e-6  # SB3's SquashedDiagGaussianDistribution epsilon
HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)

# SAC settings that must be equal across the stacked agents (they share one optimizer step).
SHARED_SETTINGS = ("gamma", "tau", "batch_size", "target_update_interval")


class NotStackable(ValueError):
    """The learners cannot share one stacked update (the message says why)."""


@dataclass
class _Layout:
    obs: list[int]  # each agent's model input size (its view, plus a joint critic's tail)
    actor_obs: list[int]  # the part of it the actor reads
    act: list[int]
    hidden: list[int]
    layer_norm: bool


def _linears(seq: nn.Module) -> list[nn.Linear]:
    return [m for m in seq.modules() if isinstance(m, nn.Linear)]


def _check(models) -> _Layout:
    first = models[0]
    for m in models:
        policy = m.policy
        extractors = (policy.actor.features_extractor, policy.critic.features_extractor)
        if m.use_sde or policy.critic.n_critics != 2 or any(
                any(True for _ in e.parameters()) for e in extractors):
            raise NotStackable("stacked SAC needs gSDE off, 2 critics and feature extractors "
                               "without parameters (flatten or slice)")
        if m.ent_coef_optimizer is None:
            raise NotStackable("stacked SAC needs a learned entropy coefficient (ent_coef auto)")
        if not isinstance(policy.actor.mu, nn.Linear):
            raise NotStackable("stacked SAC needs plain linear actor heads (not split heads)")
        if policy.actor_kwargs["activation_fn"] is not nn.ReLU:
            raise NotStackable("stacked SAC needs ReLU activations")
        if not isinstance(m.learning_rate, float) and not isinstance(m.learning_rate, int):
            raise NotStackable("stacked SAC needs a constant learning rate")
        for key in SHARED_SETTINGS:
            if getattr(m, key) != getattr(first, key):
                raise NotStackable(f"stacked SAC needs the same {key} for every agent")
        if m.learning_rate != first.learning_rate:
            raise NotStackable("stacked SAC needs the same learning_rate for every agent")
    hidden = [l.out_features for l in _linears(first.policy.actor.latent_pi)]
    ln = {bool(getattr(m.policy, "critic_layer_norm", False)) for m in models}
    for m in models:
        if [l.out_features for l in _linears(m.policy.actor.latent_pi)] != hidden or \
                [l.out_features for l in _linears(m.policy.critic.qf0)][:-1] != hidden:
            raise NotStackable("stacked SAC needs the same hidden layers for every agent")
    if len(ln) > 1:
        raise NotStackable("stacked SAC needs the same critic_layer_norm for every agent")
    return _Layout(obs=[m.observation_space.shape[0] for m in models],
                   actor_obs=[_linears(m.policy.actor.latent_pi)[0].in_features for m in models],
                   act=[m.action_space.shape[0] for m in models], hidden=hidden,
                   layer_norm=ln.pop())


class StackedSAC:
    """The SAC update of `models` (SB3 SAC instances), all agents in one batched step."""

    def __init__(self, models: list):
        self.models = list(models)
        self.n = len(models)
        self.layout = lay = _check(self.models)
        self.max_obs, self.max_actor, self.max_act = max(lay.obs), max(lay.actor_obs), max(lay.act)
        n, h = self.n, lay.hidden
        z = lambda *shape: th.zeros(*shape)  # noqa: E731
        # Actor: hidden layers, then mean and log-std heads; weights [N, out, in].
        sizes = [self.max_actor, *h]
        self.actor_w = [z(n, b, a) for a, b in zip(sizes[:-1], sizes[1:])]
        self.actor_b = [z(n, b) for b in h]
        self.mu_w, self.mu_b = z(n, self.max_act, h[-1]), z(n, self.max_act)
        self.ls_w, self.ls_b = z(n, self.max_act, h[-1]), z(n, self.max_act)
        # Critics: 2 per agent, [N·2, out, in]; input = [obs padded | action padded].
        csizes = [self.max_obs + self.max_act, *h]
        self.critic_w = [z(2 * n, b, a) for a, b in zip(csizes[:-1], csizes[1:])] + [z(2 * n, 1, h[-1])]
        self.critic_b = [z(2 * n, b) for b in h] + [z(2 * n, 1)]
        self.ln_w = [z(2 * n, b) for b in h] if lay.layer_norm else []
        self.ln_b = [z(2 * n, b) for b in h] if lay.layer_norm else []
        self.target = [z(2 * n, *w.shape[1:]) for w in self.critic_w]
        self.target_b = [z(2 * n, *b.shape[1:]) for b in self.critic_b]
        self.target_ln_w = [z(2 * n, b) for b in h] if lay.layer_norm else []
        self.target_ln_b = [z(2 * n, b) for b in h] if lay.layer_norm else []
        self.log_alpha = z(n)
        # Masks: the real entries of each agent's padded action and actor input.
        self.act_mask = th.zeros(n, 1, self.max_act)
        self.actor_mask = th.zeros(n, 1, self.max_actor)
        for i in range(n):
            self.act_mask[i, 0, : lay.act[i]] = 1.0
            self.actor_mask[i, 0, : lay.actor_obs[i]] = 1.0
        self.target_entropy = th.tensor([float(m.target_entropy) for m in self.models])
        # (stacked view, SB3 tensor) of every parameter, built once: the views stay valid (the
        # stacked tensors are never reallocated, SB3 loads into its tensors in place), and one
        # foreach copy moves them all (building the pairs each update cost ~9 % of it).
        pairs = [pair for i in range(self.n) for pair in self._pairs(i)]
        self._stacked_views = [a for a, _ in pairs]
        self._sb3_tensors = [b for _, b in pairs]
        self.copy_in()
        for t in self.actor_params + self.critic_params + [self.log_alpha]:
            t.requires_grad_(True)
        first = self.models[0]
        group = first.actor.optimizer.param_groups[0]
        adam = {k: group[k] for k in ("lr", "betas", "eps", "weight_decay", "amsgrad")}
        alpha_group = first.ent_coef_optimizer.param_groups[0]
        # foreach: Adam's multi-tensor form, the same arithmetic with a few calls instead of
        # a Python loop over every tensor.
        self.actor_opt = th.optim.Adam(self.actor_params, **adam, foreach=True)
        self.critic_opt = th.optim.Adam(self.critic_params, **adam, foreach=True)
        self.alpha_opt = th.optim.Adam([self.log_alpha], **{
            k: alpha_group[k] for k in ("lr", "betas", "eps", "weight_decay", "amsgrad")},
            foreach=True)
        self.gamma, self.tau = first.gamma, first.tau
        self._targets = self.target + self.target_b + self.target_ln_w + self.target_ln_b
        self._online = self.critic_params
        self._actor_params = self.actor_params

    # ------------------------------------------------------------------ parameters in and out
    @property
    def actor_params(self) -> list[th.Tensor]:
        return [*self.actor_w, *self.actor_b, self.mu_w, self.mu_b, self.ls_w, self.ls_b]

    @property
    def critic_params(self) -> list[th.Tensor]:
        return [*self.critic_w, *self.critic_b, *self.ln_w, *self.ln_b]

    def _pairs(self, i: int):
        """(stacked tensor view, SB3 tensor) for agent i, every parameter and target."""
        lay, m = self.layout, self.models[i]
        actor = m.policy.actor
        lin = _linears(actor.latent_pi)
        o, ao, a = lay.obs[i], lay.actor_obs[i], lay.act[i]
        pairs = [(self.actor_w[0][i, :, :ao], lin[0].weight)]
        pairs += [(w[i], l.weight) for w, l in zip(self.actor_w[1:], lin[1:])]
        pairs += [(b[i], l.bias) for b, l in zip(self.actor_b, lin)]
        pairs += [(self.mu_w[i, :a], actor.mu.weight), (self.mu_b[i, :a], actor.mu.bias),
                  (self.ls_w[i, :a], actor.log_std.weight), (self.ls_b[i, :a], actor.log_std.bias)]
        for critic, ws, bs, lws, lbs in (
                (m.policy.critic, self.critic_w, self.critic_b, self.ln_w, self.ln_b),
                (m.policy.critic_target, self.target, self.target_b, self.target_ln_w,
                 self.target_ln_b)):
            for k, q_net in enumerate(critic.q_networks):
                j = 2 * i + k
                qlin = _linears(q_net)
                first = qlin[0].weight  # [H, o + a]: observation columns, then action columns
                pairs += [(ws[0][j, :, :o], first[:, :o]),
                          (ws[0][j, :, self.max_obs:self.max_obs + a], first[:, o:])]
                pairs += [(w[j], l.weight) for w, l in zip(ws[1:], qlin[1:])]
                pairs += [(b[j], l.bias) for b, l in zip(bs, qlin)]
                norms = [x for x in q_net if isinstance(x, nn.LayerNorm)]
                pairs += [(w[j], x.weight) for w, x in zip(lws, norms)]
                pairs += [(b[j], x.bias) for b, x in zip(lbs, norms)]
        return pairs

    @th.no_grad()
    def copy_in(self) -> None:
        """Stacked parameters ← the SB3 models (after construction or a load)."""
        th._foreach_copy_(self._stacked_views, self._sb3_tensors)
        for i, m in enumerate(self.models):
            self.log_alpha[i] = m.log_ent_coef.detach()[0]

    @th.no_grad()
    def copy_out(self) -> None:
        """SB3 models ← the stacked parameters (after each update)."""
        th._foreach_copy_(self._sb3_tensors, self._stacked_views)
        for i, m in enumerate(self.models):
            m.log_ent_coef.data[0] = self.log_alpha[i]

    def optimizer_state(self) -> dict:
        return {"actor": self.actor_opt.state_dict(), "critic": self.critic_opt.state_dict(),
                "alpha": self.alpha_opt.state_dict()}

    def load_optimizer_state(self, state: dict) -> None:
        self.actor_opt.load_state_dict(state["actor"])
        self.critic_opt.load_state_dict(state["critic"])
        self.alpha_opt.load_state_dict(state["alpha"])

    # ------------------------------------------------------------------ networks
    def _actor(self, obs: th.Tensor, noise: th.Tensor):
        """Squashed Gaussian actions and their log-probabilities, [N, B, A] and [N, B, 1]."""
        x = obs[..., : self.max_actor] * self.actor_mask
        for w, b in zip(self.actor_w, self.actor_b):
            x = F.relu(th.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2)))
        mean = th.baddbmm(self.mu_b.unsqueeze(1), x, self.mu_w.transpose(1, 2))
        log_std = th.clamp(th.baddbmm(self.ls_b.unsqueeze(1), x, self.ls_w.transpose(1, 2)),
                           LOG_STD_MIN, LOG_STD_MAX)
        gaussian = mean + th.exp(log_std) * noise
        action = th.tanh(gaussian)
        # Normal log-density of the Gaussian action, minus tanh's log-Jacobian, real dims only.
        log_prob = -0.5 * noise ** 2 - log_std - HALF_LOG_2PI - th.log(1 - action ** 2 + SQUASH_EPS)
        log_prob = (log_prob * self.act_mask).sum(dim=2, keepdim=True)
        return action * self.act_mask, log_prob

    def _critics(self, obs: th.Tensor, action: th.Tensor, ws, bs, lws, lbs) -> th.Tensor:
        """Both Q-values of every agent, [N, 2, B, 1]."""
        n, batch = obs.shape[0], obs.shape[1]
        x = th.cat([obs, action], dim=2).repeat_interleave(2, dim=0)  # [2N, B, in]
        for layer, (w, b) in enumerate(zip(ws, bs)):
            x = th.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2))
            if layer < len(ws) - 1:
                if lws:
                    x = F.layer_norm(x, x.shape[-1:]) * lws[layer].unsqueeze(1) + lbs[layer].unsqueeze(1)
                x = F.relu(x)
        return x.view(n, 2, batch, 1)

    # ------------------------------------------------------------------ the update
    def sample(self, batch_size: int) -> tuple[th.Tensor, ...]:
        """Each agent's batch from its own buffer (SB3's sampling), padded and stacked."""
        return self.stack([m.replay_buffer.sample(batch_size) for m in self.models])

    def stack(self, samples) -> tuple[th.Tensor, ...]:
        """SB3 ReplayBufferSamples, one per agent → padded [N, B, ·] tensors."""
        n, lay, batch_size = self.n, self.layout, len(samples[0].rewards)
        obs = th.zeros(n, batch_size, self.max_obs)
        nxt = th.zeros(n, batch_size, self.max_obs)
        act = th.zeros(n, batch_size, self.max_act)
        rew = th.zeros(n, batch_size, 1)
        done = th.zeros(n, batch_size, 1)
        for i, s in enumerate(samples):
            obs[i, :, : lay.obs[i]] = s.observations
            nxt[i, :, : lay.obs[i]] = s.next_observations
            act[i, :, : lay.act[i]] = s.actions
            rew[i] = s.rewards
            done[i] = s.dones
        return obs, act, nxt, rew, done

    def draw_noise(self, batch_size: int) -> th.Tensor:
        """Standard normal noise, [N, 2B, A]: each agent's for the batch, then its next states,
        in SB3's order (agent by agent)."""
        noise = th.zeros(self.n, 2 * batch_size, self.max_act)
        for i, a in enumerate(self.layout.act):
            noise[i, :batch_size, :a] = th.randn(batch_size, a)
            noise[i, batch_size:, :a] = th.randn(batch_size, a)
        return noise

    def train(self, gradient_steps: int, batches=None, noises=None) -> dict[str, np.ndarray]:
        """`gradient_steps` updates of every agent, as SB3's `SAC.train` (batches and noise are
        sampled here unless given: the equality test passes SB3's)."""
        batch_size = self.models[0].batch_size
        losses = {k: [] for k in ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss")}
        for step in range(gradient_steps):
            obs, act, nxt, rew, done = batches[step] if batches else self.sample(batch_size)
            noise = noises[step] if noises else self.draw_noise(batch_size)
            # The actor on the batch and on the next states in one pass (as two SB3 calls).
            both, both_log_prob = self._actor(th.cat([obs, nxt], dim=1), noise)
            actions_pi, log_prob = both[:, :batch_size], both_log_prob[:, :batch_size]
            next_actions = both[:, batch_size:].detach()
            next_log_prob = both_log_prob[:, batch_size:].detach()

            ent_coef = th.exp(self.log_alpha.detach()).view(-1, 1, 1)
            alpha_loss = -(self.log_alpha.view(-1, 1, 1)
                           * (log_prob + self.target_entropy.view(-1, 1, 1)).detach()).mean(dim=(1, 2))
            self.alpha_opt.zero_grad()
            alpha_loss.sum().backward()
            self.alpha_opt.step()

            with th.no_grad():
                next_q = self._critics(nxt, next_actions, self.target, self.target_b,
                                       self.target_ln_w, self.target_ln_b).min(dim=1).values
                next_q = next_q - ent_coef * next_log_prob
                target_q = rew + (1 - done) * self.gamma * next_q
            q = self._critics(obs, act, self.critic_w, self.critic_b, self.ln_w, self.ln_b)
            # SB3: 0.5 · Σ over the two critics of the batch-mean squared error, per agent.
            critic_loss = 0.5 * ((q - target_q.unsqueeze(1)) ** 2).mean(dim=(2, 3)).sum(dim=1)
            self.critic_opt.zero_grad()
            critic_loss.sum().backward()
            self.critic_opt.step()

            q_pi = self._critics(obs, actions_pi, self.critic_w, self.critic_b, self.ln_w,
                                 self.ln_b).min(dim=1).values
            actor_loss = (ent_coef * log_prob - q_pi).mean(dim=(1, 2))
            # Only the actor's gradients: SB3's backward also fills the critic's, which its
            # next critic step zeroes unused; skipping them saves their weight products.
            grads = th.autograd.grad(actor_loss.sum(), self._actor_params)
            for param, grad in zip(self._actor_params, grads):
                param.grad = grad
            self.actor_opt.step()

            with th.no_grad():  # Polyak, as SB3's polyak_update: mul by 1 − τ, add τ·online
                th._foreach_mul_(self._targets, 1 - self.tau)
                th._foreach_add_(self._targets, self._online, alpha=self.tau)
            for key, value in (("actor_loss", actor_loss), ("critic_loss", critic_loss),
                               ("ent_coef", ent_coef.view(-1)), ("ent_coef_loss", alpha_loss)):
                losses[key].append(value.detach().numpy().copy())
        self.copy_out()
        for m in self.models:
            set_update_count(m, update_count(m) + gradient_steps)
        return {k: np.mean(v, axis=0) for k, v in losses.items()}
