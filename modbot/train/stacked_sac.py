"""Training stage: the SAC update of N agents (modbot's own, modbot/train/sac_model.py) as one
batched step; N = 1 is one agent's update.

SB3's `SAC.train` is the reference; this computes the same update for every agent at once.
Each agent's layers are stacked along a leading agent axis (padded to the largest input and
action size) and every layer runs as one batched matmul, so one update of N small networks
costs about what one SB3 update costs: the time goes to per-operation overhead, not arithmetic
(2×64 networks at batch 256). The forward and backward passes are written out
(modbot/train/sac_math.py: no autograd) and each optimizer is one Adam on one flat buffer.
Agent i's losses depend only on agent i's parameters, and Adam is elementwise, so the stacked
update is the N separate updates; padded weights see zero inputs, get zero gradients and stay
zero. `tests/test_stacked_sac.py` checks the result against SB3's own `train()` step by step,
with the same batches and the same Gaussian noise.

The agents' `SacModel`s stay their public face (acting, saving, loading, inference): the
stacked parameters are copied out into them after an update and in from them after a load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from torch import nn

from modbot.train.replay import ReplayBuffer
from modbot.train.sac_math import (FlatAdam, FlatBuffer, actor_backward, actor_forward,
                                   critic_backward, critic_forward, critic_targets,
                                   fused_layers)
from modbot.train.sac_model import ADAM_BETAS, ADAM_EPS, SacModel, SplitLinear

# SAC settings that must be equal across the stacked agents (they share one optimizer step).
SHARED_SETTINGS = ("gamma", "tau", "batch_size", "target_update_interval", "learning_rate",
                   "critic_layer_norm", "target_q_clamp", "actor_average_tau", "hidden")


class NotStackable(ValueError):
    """The learners cannot share one stacked update (the message says why)."""


@dataclass
class _Layout:
    obs: list[int]  # each agent's model input size (its view, plus a joint critic's tail)
    actor_obs: list[int]  # the part of it the actor reads
    act: list[int]
    hidden: list[int]
    layer_norm: bool


def linear_layers(seq: nn.Module) -> list[nn.Linear]:
    return [m for m in seq.modules() if isinstance(m, nn.Linear)]


def _check(models: list[SacModel]) -> _Layout:
    first = models[0].settings
    for m in models:
        for key in SHARED_SETTINGS:
            if getattr(m.settings, key) != getattr(first, key):
                raise NotStackable(f"stacked SAC needs the same {key} for every agent")
    if len({m.learn_ent_coef for m in models}) > 1:
        raise NotStackable("stacked SAC needs every agent's entropy coefficient learned "
                           "(ent_coef auto), or every one fixed")
    return _Layout(obs=[m.obs_dim for m in models],
                   actor_obs=[m.actor_obs_dim or m.obs_dim for m in models],
                   act=[m.act_dim for m in models], hidden=list(first.hidden),
                   layer_norm=first.critic_layer_norm)


def head_layers(layer: nn.Module) -> list[nn.Linear]:
    """A head's linear layers in output order (one, or a split head's per-cluster ones)."""
    return list(layer.heads) if isinstance(layer, SplitLinear) else [layer]


def _gatherable(source, obs_width: int, act_width: int) -> bool:
    """What the compiled gather reads raw: modbot's ReplayBuffer (C-contiguous float32
    [capacity, 1, ·] arrays), with the agent's widths (a wrong layout would read past them)."""
    if not isinstance(source, ReplayBuffer):
        return False
    cap = source.buffer_size
    widths = (obs_width, obs_width, act_width, None, None, None)
    for array, width in zip(source.arrays(), widths):
        if (array.dtype != np.float32 or not array.flags.c_contiguous
                or array.shape[:2] != (cap, 1)
                or array.shape[2:] != (() if width is None else (width,))):
            return False
    return True


class StackedSAC:
    """The SAC update of `models` (modbot's SacModel), all agents in one batched step. Their
    `target_q_clamp` setting: bootstrapped Q-values clamped to ±bound (the original code's
    defect, modbot/train/algorithms.py)."""

    def __init__(self, models: list[SacModel], averaged_actors: list | None = None):
        """`averaged_actors` (one per model, where their `actor_average_tau` is set): the
        deployed moving average of each actor's weights (learners.SacLearner), kept here as one
        flat buffer and moved by one operation per update."""
        average_tau = models[0].settings.actor_average_tau
        self.models = list(models)
        self.n = len(models)
        self.layout = lay = _check(self.models)
        self.target_q_clamp = self.models[0].settings.target_q_clamp
        self.learn_alpha = self.models[0].learn_ent_coef
        self.fixed_alpha = None if self.learn_alpha else th.tensor(
            [m.fixed_ent_coef for m in self.models]).view(-1, 1, 1)
        self.max_obs, self.max_actor, self.max_act = max(lay.obs), max(lay.actor_obs), max(lay.act)
        n, h, a = self.n, lay.hidden, self.max_act
        # Actor: hidden layers, then mean and log-std heads; weights [N, out, in], in the
        # order of `actor_params` (one flat buffer: its Adam is one tensor's).
        sizes = [self.max_actor, *h]
        self.actor = FlatBuffer([(n, o, i) for i, o in zip(sizes[:-1], sizes[1:])]
                                + [(n, o) for o in h]
                                + [(n, a, h[-1]), (n, a), (n, a, h[-1]), (n, a)])
        k = len(h)
        self.actor_w, self.actor_b = self.actor.views[:k], self.actor.views[k:2 * k]
        self.mu_w, self.mu_b, self.ls_w, self.ls_b = self.actor.views[2 * k:]
        # Critics: 2 per agent, [N·2, out, in]; input = [obs padded | action padded].
        csizes = [self.max_obs + a, *h, 1]
        shapes = ([(2 * n, o, i) for i, o in zip(csizes[:-1], csizes[1:])]
                  + [(2 * n, o) for o in csizes[1:]]
                  + ([(2 * n, o) for o in h] * 2 if lay.layer_norm else []))
        self.critic, self.target_net = FlatBuffer(shapes), FlatBuffer(shapes)
        self.critic_w, self.critic_b, self.ln_w, self.ln_b = self._critic_parts(self.critic)
        self.target, self.target_b, self.target_ln_w, self.target_ln_b = self._critic_parts(
            self.target_net)
        self.alpha = FlatBuffer([(n,)])
        self.log_alpha = self.alpha.views[0]
        # Masks: the real entries of each agent's padded action and actor input.
        self.act_mask = th.zeros(n, 1, a)
        self.actor_mask = th.zeros(n, 1, self.max_actor)
        for i in range(n):
            self.act_mask[i, 0, : lay.act[i]] = 1.0
            self.actor_mask[i, 0, : lay.actor_obs[i]] = 1.0
        self.target_entropy = th.tensor([float(m.target_entropy) for m in self.models])
        # (stacked view, SB3 tensor) of every parameter, built once: the views stay valid (the
        # stacked tensors are never reallocated, SB3 loads into its tensors in place), and one
        # foreach copy moves them all.
        pairs = [pair for i in range(self.n) for pair in self._pairs(i)]
        self.average_tau = average_tau
        self.average = None
        if average_tau is not None:
            self.average = FlatBuffer([tuple(v.shape) for v in self.actor.views])
            pairs += [pair for i, actor in enumerate(averaged_actors)
                      for pair in self._actor_pairs(i, actor, self.average.views)]
        self._stacked_views = [s for s, _ in pairs]
        self._sb3_tensors = [t for _, t in pairs]
        self.copy_in()
        # Acting: NumPy views of the live actor weights ([N, in, out], float32), and the
        # padded input; no copy after an update is needed.
        self._np_actor = [(w.numpy().transpose(0, 2, 1), b.numpy()[:, None, :])
                          for w, b in zip(self.actor_w, self.actor_b)]
        self._np_heads = [(w.numpy().transpose(0, 2, 1), b.numpy()[:, None, :])
                          for w, b in ((self.mu_w, self.mu_b), (self.ls_w, self.ls_b))]
        self._act_input = np.zeros((n, 1, self.max_actor), dtype=np.float32)
        first = self.models[0].settings
        adam = {"lr": first.learning_rate, "betas": ADAM_BETAS, "eps": ADAM_EPS}
        self.actor_opt = FlatAdam(self.actor, **adam)
        self.critic_opt = FlatAdam(self.critic, **adam)
        self.alpha_opt = FlatAdam(self.alpha, **adam)
        self.gamma, self.tau = first.gamma, first.tau
        self.batch_size = first.batch_size
        self.target_update_interval = first.target_update_interval
        # The sampled batch, stacked and padded: reused every step (NumPy views of the
        # tensors the update reads, so one copy per field and agent and no conversions).
        b = self.batch_size
        self._batch = (th.zeros(n, b, self.max_obs), th.zeros(n, b, a),
                       th.zeros(n, b, self.max_obs), th.zeros(n, b, 1), th.zeros(n, b, 1))
        self._batch_np = [t.numpy() for t in self._batch]
        self._batch_addresses = tuple(t.ctypes.data for t in self._batch_np)
        # Per agent and column: the normalizer's mean, std and clip bound (0, 1, ∞: unchanged).
        self._norm_stats = (np.zeros((n, 1, self.max_obs)), np.ones((n, 1, self.max_obs)),
                            np.full((n, 1, self.max_obs), np.inf))

    def _critic_parts(self, buffer: FlatBuffer):
        """A critic buffer's views: weights, biases, LayerNorm weights and biases per layer."""
        k, views = len(self.layout.hidden), buffer.views
        layers = k + 1
        ws, bs = views[:layers], views[layers:2 * layers]
        lws = views[2 * layers:2 * layers + k] if self.layout.layer_norm else []
        lbs = views[2 * layers + k:] if self.layout.layer_norm else []
        return ws, bs, lws, lbs

    # ------------------------------------------------------------------ parameters in and out
    @property
    def actor_params(self) -> list[th.Tensor]:
        return list(self.actor.views)

    @property
    def critic_params(self) -> list[th.Tensor]:
        return list(self.critic.views)

    def _actor_pairs(self, i: int, actor: nn.Module, views: list[th.Tensor]):
        """(stacked view, SB3 tensor) for agent i's actor `actor`, into actor buffer `views`."""
        k = len(self.layout.hidden)
        ws, bs, (mu_w, mu_b, ls_w, ls_b) = views[:k], views[k:2 * k], views[2 * k:]
        lin = linear_layers(actor.latent_pi)
        pairs = [(ws[0][i, :, :self.layout.actor_obs[i]], lin[0].weight)]
        pairs += [(w[i], l.weight) for w, l in zip(ws[1:], lin[1:])]
        pairs += [(b[i], l.bias) for b, l in zip(bs, lin)]
        for stacked_w, stacked_b, head in ((mu_w, mu_b, actor.mu), (ls_w, ls_b, actor.log_std)):
            row = 0  # a split head's clusters, one after another
            for part in head_layers(head):
                rows = slice(row, row + part.out_features)
                pairs += [(stacked_w[i, rows], part.weight), (stacked_b[i, rows], part.bias)]
                row += part.out_features
        return pairs

    def _pairs(self, i: int):
        """(stacked tensor view, SB3 tensor) for agent i, every parameter and target."""
        lay, m = self.layout, self.models[i]
        o = lay.obs[i]
        pairs = self._actor_pairs(i, m.actor, self.actor.views)
        for critic, ws, bs, lws, lbs in (
                (m.critic, self.critic_w, self.critic_b, self.ln_w, self.ln_b),
                (m.critic_target, self.target, self.target_b, self.target_ln_w,
                 self.target_ln_b)):
            for k, q_net in enumerate(critic.q_networks):
                j = 2 * i + k
                qlin = linear_layers(q_net)
                first = qlin[0].weight  # [H, o + a]: observation columns, then action columns
                pairs += [(ws[0][j, :, :o], first[:, :o]),
                          (ws[0][j, :, self.max_obs:self.max_obs + lay.act[i]], first[:, o:])]
                pairs += [(w[j], l.weight) for w, l in zip(ws[1:], qlin[1:])]
                pairs += [(b[j], l.bias) for b, l in zip(bs, qlin)]
                norms = [x for x in q_net if isinstance(x, nn.LayerNorm)]
                pairs += [(w[j], x.weight) for w, x in zip(lws, norms)]
                pairs += [(b[j], x.bias) for b, x in zip(lbs, norms)]
        return pairs

    @th.no_grad()
    def copy_in(self) -> None:
        """Stacked parameters ← the agents' models (after construction or a load)."""
        th._foreach_copy_(self._stacked_views, self._sb3_tensors)
        for i, m in enumerate(self.models):
            self.log_alpha[i] = m.log_ent_coef.detach()[0]

    @th.no_grad()
    def copy_out(self) -> None:
        """The agents' models ← the stacked parameters (after an update)."""
        th._foreach_copy_(self._sb3_tensors, self._stacked_views)
        for i, m in enumerate(self.models):
            m.log_ent_coef.data[0] = self.log_alpha[i]

    # The optimizer state file: format 2 holds each flat Adam's moments; format 1 (modbot
    # before the written-out update) held torch Adam state dicts over the same parameters in
    # the same order, which concatenate into the flat moments.
    STATE_FORMAT = 2

    def optimizer_state(self) -> dict:
        return {"format": th.tensor(self.STATE_FORMAT), "actor": self.actor_opt.state(),
                "critic": self.critic_opt.state(), "alpha": self.alpha_opt.state()}

    def load_optimizer_state(self, state: dict, where: str = "the stacked optimizer state") -> None:
        for key, opt in (("actor", self.actor_opt), ("critic", self.critic_opt),
                         ("alpha", self.alpha_opt)):
            part = state[key]
            if "format" not in state:  # format 1: torch.optim.Adam.state_dict()
                moments = [part["state"][j] for j in sorted(part["state"])]
                part = {"steps": moments[0]["step"] if moments else th.tensor(0),
                        "exp_avg": th.cat([s["exp_avg"].reshape(-1) for s in moments]),
                        "exp_avg_sq": th.cat([s["exp_avg_sq"].reshape(-1) for s in moments])}
            opt.load_state(part, f"{where}: {key}")

    # ------------------------------------------------------------------ acting
    def act(self, inputs: list[np.ndarray]) -> list[np.ndarray]:
        """Every agent's exploring action (a squashed-Gaussian sample of its current policy,
        as SB3's `predict(deterministic=False)`) for its model input, in one batched NumPy pass
        over the live weights; the noise comes from torch's generator, as SB3's does."""
        x = self._act_input
        for i, v in enumerate(inputs):
            k = self.layout.actor_obs[i]
            x[i, 0, :k] = v[:k]
        for w, b in self._np_actor:
            x = np.matmul(x, w)
            x += b
            np.maximum(x, 0.0, out=x)
        (mw, mb), (lw, lb) = self._np_heads
        mean = np.matmul(x, mw) + mb
        log_std = np.clip(np.matmul(x, lw) + lb, -20.0, 2.0)
        noise = th.randn(self.n, 1, self.max_act).numpy()
        action = np.tanh(mean + np.exp(log_std) * noise)[:, 0]
        return [action[i, :a].astype(np.float64) for i, a in enumerate(self.layout.act)]

    # ------------------------------------------------------------------ batches
    def sample(self, batch_size: int) -> tuple[th.Tensor, ...]:
        """Each agent's batch from its own buffer, drawn as SB3's `sample` draws it (the
        same calls to NumPy's global generator, so the same transitions), gathered raw into
        the stacked, padded batch and normalized for every agent at once (as each buffer's
        ViewNormalization would: the same float64 arithmetic)."""
        buffers = [m.replay_buffer for m in self.models]
        obs, act, nxt, rew, done = self._batch_np
        if batch_size != obs.shape[1]:  # the batch arrays are the settings' size, reused
            raise ValueError(f"a batch of {batch_size}: this update's batch_size is "
                             f"{obs.shape[1]}")
        lay = self.layout
        fused = fused_layers()
        for i, buf in enumerate(buffers):
            n_demo = buf.demo_count(batch_size)
            start, o = 0, lay.obs[i]
            for source, count in ((buf, batch_size - n_demo),
                                  (buf.demonstrations, n_demo)):
                if count == 0:
                    continue
                upper = source.buffer_size if source.full else source.pos
                rows = np.random.randint(0, upper, size=count)
                np.random.randint(0, high=1, size=(count,))  # SB3 draws the env index too
                if fused is not None and _gatherable(source, o, lay.act[i]):
                    self._gather(fused, i, start, upper, rows, source)
                else:  # the NumPy twin (MODBOT_NATIVE=0, or a buffer of another layout)
                    part = slice(start, start + count)
                    obs[i, part, :o] = source.observations[rows, 0]
                    nxt[i, part, :o] = source.next_observations[rows, 0]
                    act[i, part, : lay.act[i]] = source.actions[rows, 0]
                    rew[i, part, 0] = source.rewards[rows, 0]
                    done[i, part, 0] = source.dones[rows, 0] * (1 - source.timeouts[rows, 0])
                start += count
        self._normalize([b.normalization for b in buffers])
        return self._batch

    def _gather(self, fused, i: int, start: int, upper: int, rows: np.ndarray, source) -> None:
        """`sample`'s copy of one buffer's rows into agent i's part of the batch from row
        `start`, as one compiled call (modbot/train/fused_layers.c)."""
        obs, act = self._batch_np[:2]
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        o, a = obs.shape[2], act.shape[2]
        at = i * obs.shape[1] + start  # the first row of the part, in rows of the batch
        d_obs, d_act, d_next, d_rew, d_done = self._batch_addresses
        fused.gather_transitions(
            len(rows), upper, source.observations.shape[2], source.actions.shape[2], o, a,
            rows.ctypes.data, *source.addresses(),
            d_obs + 4 * at * o, d_next + 4 * at * o, d_act + 4 * at * a, d_rew + 4 * at,
            d_done + 4 * at)

    def _normalize(self, normalizations) -> None:
        """obs and next obs of the stacked batch ← clip((x − mean) / std) in the columns each
        agent's ViewNormalization normalizes (its observation values; not previous actions or
        a joint critic's other actions)."""
        mean, std, bound = self._norm_stats
        columns = []
        for i, norm in enumerate(normalizations):
            stats = None if norm is None else norm.normalizer()
            if stats is None or not stats.enabled:
                continue
            k = len(norm.indices)
            mean[i, 0, :k] = stats.mean[norm.indices]
            std[i, 0, :k] = stats.cached_std()[norm.indices]
            bound[i, 0, :k] = stats.clip
            columns.append(k)
        if not columns:
            return
        width = max(columns)
        fused = fused_layers()
        for x in (self._batch_np[0], self._batch_np[2]):
            if fused is not None:  # one compiled pass, NumPy's arithmetic (fused_layers.c)
                fused.normalize_columns(x.shape[0], x.shape[1], width, x.shape[2], x.ctypes.data,
                                        mean.ctypes.data, std.ctypes.data, bound.ctypes.data)
                continue
            part = x[..., :width]
            y = (part - mean[..., :width]) / std[..., :width]
            np.clip(y, -bound[..., :width], bound[..., :width], out=y)
            part[...] = y

    def stack(self, samples) -> tuple[th.Tensor, ...]:
        """Per-agent batches (anything with SB3's ReplayBufferSamples fields: the equality tests
        pass SB3's) → padded [N, B, ·] tensors."""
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
        """Standard normal noise, [N, 2B, A], zero in padded action entries: each agent's for
        the batch, then for its next states."""
        return th.randn(self.n, 2 * batch_size, self.max_act).mul_(self.act_mask)

    # ------------------------------------------------------------------ the update
    def _critics(self, obs, action, target: bool):
        parts = ((self.target, self.target_b, self.target_ln_w, self.target_ln_b) if target
                 else (self.critic_w, self.critic_b, self.ln_w, self.ln_b))
        x = th.cat([obs, action], dim=2)  # each agent's input twice, for its two critics:
        x = x.unsqueeze(1).expand(-1, 2, -1, -1).reshape(2 * self.n, *x.shape[1:])  # [2N, B, in]
        return critic_forward(*parts, x, keep=not target)

    @th.no_grad()
    def train(self, gradient_steps: int, batches=None, noises=None,
              copy_out: bool = True) -> dict[str, np.ndarray]:
        """`gradient_steps` updates of every agent, as SB3's `SAC.train` (batches and noise are
        sampled here unless given: the equality test passes SB3's). `copy_out=False` leaves
        the agents' models behind until `copy_out()` (the trainer's loop acts with `act`)."""
        n, batch_size = self.n, self.batch_size
        losses = {k: [] for k in ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss")}
        target_entropy = self.target_entropy.view(-1, 1, 1)
        first_rows = slice(0, batch_size)
        for step in range(gradient_steps):
            obs, act, nxt, rew, done = batches[step] if batches else self.sample(batch_size)
            noise = noises[step] if noises else self.draw_noise(batch_size)
            batch_size = obs.shape[1]
            first_rows = slice(0, batch_size)
            # The actor on the batch and on the next states in one pass (as two SB3 calls).
            x = th.cat([obs, nxt], dim=1)[..., : self.max_actor] * self.actor_mask
            pi = actor_forward(self.actor_w, self.actor_b, self.mu_w, self.mu_b, self.ls_w,
                               self.ls_b, x, noise, self.act_mask)
            actions_pi, log_prob = pi.action[:, :batch_size], pi.log_prob[:, :batch_size]
            next_actions, next_log_prob = pi.action[:, batch_size:], pi.log_prob[:, batch_size:]

            # Entropy coefficient: its value before this step's update serves both losses.
            ent_coef = (th.exp(self.log_alpha).view(-1, 1, 1) if self.fixed_alpha is None
                        else self.fixed_alpha)
            entropy_gap = (log_prob + target_entropy).mean(dim=(1, 2))
            alpha_loss = -(self.log_alpha * entropy_gap)
            if self.learn_alpha:  # ent_coef auto; a fixed one stays where it was set
                self.alpha_opt.grads.flat.copy_(-entropy_gap)
                self.alpha_opt.step()

            next_q = self._critics(nxt, next_actions, target=True)
            q = self._critics(obs, act, target=False)
            d_q, critic_loss = critic_targets(next_q, next_log_prob, ent_coef, rew, done, q.out,
                                              self.gamma, self.target_q_clamp)
            critic_backward(self.critic_w, self.ln_w, q, d_q,
                            grads=self._critic_parts(self.critic_opt.grads))
            self.critic_opt.step()

            # Actor: mean over the batch of α·log π − min(Q1, Q2), through the updated critics;
            # only the gradient with respect to the action flows back (not the critics').
            q_pi = self._critics(obs, actions_pi, target=False)
            q1, q2 = q_pi.out.view(n, 2, batch_size, 1).unbind(1)
            q_min = th.minimum(q1, q2)
            actor_loss = (ent_coef * log_prob - q_min).mean(dim=(1, 2))
            # The gradient goes to the smaller Q-value, to the first on a tie (as min(dim)).
            first = q1 <= q2
            d_q = th.stack([first, ~first], dim=1).to(th.float32).mul_(-1.0 / batch_size)
            columns = slice(self.max_obs, self.max_obs + self.max_act)
            d_action = critic_backward(self.critic_w, self.ln_w, q_pi,
                                       d_q.view(2 * n, batch_size, 1), input_columns=columns)
            d_action = d_action.view(n, 2, batch_size, -1).sum(dim=1)
            g = self.actor_opt.grads.views
            k = len(self.actor_w)
            actor_backward(self.actor_w, self.mu_w, self.ls_w, pi, first_rows,
                           noise[:, :batch_size], d_action, ent_coef / batch_size,
                           self.act_mask, (g[:k], g[k:2 * k], *g[2 * k:]))
            self.actor_opt.step()

            # Polyak, as SB3's polyak_update: mul by 1 − τ, add τ·online (SB3 counts the
            # interval in the gradient steps of one train() call).
            if step % self.target_update_interval == 0:
                self.target_net.flat.mul_(1 - self.tau).add_(self.critic.flat, alpha=self.tau)
            for key, value in (("actor_loss", actor_loss), ("critic_loss", critic_loss),
                               ("ent_coef", ent_coef.view(-1)), ("ent_coef_loss", alpha_loss)):
                losses[key].append(value)
        if self.average is not None:  # as gradient_steps steps towards the current weights
            weight = 1.0 - (1.0 - self.average_tau) ** gradient_steps
            self.average.flat.lerp_(self.actor.flat, weight)
        if copy_out:
            self.copy_out()
        for m in self.models:
            m.n_updates += gradient_steps
        if not self.learn_alpha:  # as SB3 logs a fixed coefficient: no loss of it
            del losses["ent_coef_loss"]
        return {k: (v[0] if len(v) == 1 else th.stack(v).mean(dim=0)).numpy()
                for k, v in losses.items()}
