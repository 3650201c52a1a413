"""Training stage: the arithmetic of one SAC gradient step for N stacked agents, forward and
backward written out (no autograd), and Adam on flat parameter buffers.

Why by hand: at this size (2×64 networks, batch 256) an eager update's time is PyTorch's
per-operation overhead, and autograd roughly doubles the operation count (a graph node, a
saved-tensor check and a gradient accumulation for every forward operation; the critic's weight
gradients in the actor's backward, which SAC throws away). Written out, the backward pass is
a handful of batched matrix products per layer, every gradient lands in place in one flat
buffer per optimizer, and each Adam step is six operations on one tensor instead of six
multi-tensor calls over every parameter. `tests/test_stacked_sac.py` holds the result to
SB3's own `SAC.train()` (autograd, per-parameter Adam).

Shapes: N agents; critics come two per agent, stacked as 2N; B a batch; every weight is
[stack, out, in] and every bias [stack, out], the layout of `modbot/train/stacked_sac.py`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch as th

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's Actor clamps log-std to this range
SQUASH_EPS = 1e-6  # SB3's SquashedDiagGaussianDistribution epsilon
HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
LAYER_NORM_EPS = 1e-5  # nn.LayerNorm's default, as in the critics

# ReLU's backward (the gradient where the output is positive, else 0): one fused operation,
# where `d * (out > 0)` takes three (compare, convert, multiply) and 7× the time here.
_relu_backward = th.ops.aten.threshold_backward.default


class FlatBuffer:
    """Tensors of the given shapes as views into one contiguous float32 buffer, in order."""

    def __init__(self, shapes: list[tuple[int, ...]]):
        sizes = [math.prod(s) for s in shapes]
        self.flat = th.zeros(sum(sizes))
        self.views = [chunk.view(shape) for chunk, shape in
                      zip(th.split(self.flat, sizes), shapes)]

    def like(self) -> "FlatBuffer":
        return FlatBuffer([tuple(v.shape) for v in self.views])


class FlatAdam:
    """torch.optim.Adam (no weight decay, no AMSGrad) on one flat parameter buffer, with the
    same arithmetic per element as torch's implementation, so the same numbers. (Not compiled:
    torch's lerp and sqrt kernels round differently from a C loop, in up to 16 % of the values
    here, and a run from a seed would part from the SB3-era run it equals today.)"""

    def __init__(self, params: FlatBuffer, lr: float, betas: tuple[float, float], eps: float):
        self.params = params
        self.grads = params.like()  # the backward pass writes into these views
        self.exp_avg = th.zeros_like(params.flat)
        self.exp_avg_sq = th.zeros_like(params.flat)
        self.lr, self.eps = float(lr), float(eps)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.steps = 0

    def step(self) -> None:
        grad = self.grads.flat
        self.steps += 1
        self.exp_avg.lerp_(grad, 1 - self.beta1)
        self.exp_avg_sq.mul_(self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
        step_size = self.lr / (1 - self.beta1 ** self.steps)
        denom = (self.exp_avg_sq.sqrt() / (1 - self.beta2 ** self.steps) ** 0.5).add_(self.eps)
        self.params.flat.addcdiv_(self.exp_avg, denom, value=-step_size)

    def state(self) -> dict[str, th.Tensor]:
        return {"steps": th.tensor(self.steps), "exp_avg": self.exp_avg.clone(),
                "exp_avg_sq": self.exp_avg_sq.clone()}

    def load_state(self, state: dict[str, th.Tensor], where: str) -> None:
        if tuple(state["steps"].shape) != ():
            raise ValueError(f"{where}: steps holds {tuple(state['steps'].shape)} values, not one")
        for key in ("exp_avg", "exp_avg_sq"):
            if tuple(state[key].shape) != tuple(self.exp_avg.shape):
                raise ValueError(f"{where}: {key} holds {tuple(state[key].shape)} values, the "
                                 f"networks {tuple(self.exp_avg.shape)}")
        steps = float(state["steps"])
        if steps < 0 or steps != int(steps):
            raise ValueError(f"{where}: steps is {steps!r}, not a count of Adam steps (≥ 0)")
        if bool((state["exp_avg_sq"] < 0).any()):  # its square root would be NaN
            raise ValueError(f"{where}: exp_avg_sq holds negative values")
        self.exp_avg.copy_(state["exp_avg"])
        self.exp_avg_sq.copy_(state["exp_avg_sq"])
        self.steps = int(state["steps"])


# ---------------------------------------------------------------------------- critics
_MEAN_WEIGHTS: dict[int, th.Tensor] = {}


def layer_norm(z: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """LayerNorm over the last axis without its affine part: (normalized, mean, 1/std). The
    means as products with a column of 1/H: at H = 64 over 4·256 rows, 2× faster here than
    torch's own layer_norm kernel, to float32 rounding (the same biased variance, same ε)."""
    width = z.shape[-1]
    ones = _MEAN_WEIGHTS.get(width)
    if ones is None:
        ones = _MEAN_WEIGHTS[width] = th.full((width, 1), 1.0 / width)
    mean = th.matmul(z, ones)
    centered = z - mean
    rstd = th.matmul(centered * centered, ones).add_(LAYER_NORM_EPS).rsqrt_()
    return centered * rstd, mean, rstd


def layer_norm_backward(d: th.Tensor, normed: th.Tensor, rstd: th.Tensor) -> th.Tensor:
    """The gradient at LayerNorm's input from the one at its (pre-affine) output:
    (d − mean(d) − x̂ · mean(d · x̂)) / std, the means again as products."""
    ones = _MEAN_WEIGHTS[d.shape[-1]]
    mean_d = th.matmul(d, ones)
    mean_dx = th.matmul(d * normed, ones)
    return (d - mean_d).sub_(normed * mean_dx).mul_(rstd)


# The same three layers fused (modbot/train/fused_layers.c), where it is built: one pass per
# row instead of a dozen torch operations over the batch. The torch code above is its twin
# (MODBOT_NATIVE=0), equal to float32 rounding.
_FUSED: list = []


def fused_layers():
    """The compiled module, or None (MODBOT_NATIVE=0, or no compiler: the torch twin runs)."""
    if not _FUSED:
        from modbot.compiled import load_extension
        _FUSED.append(load_extension("modbot_fused_layers"))
    return _FUSED[0]


def _dense(*tensors: th.Tensor) -> bool:
    """What the compiled layers read raw: contiguous float32 on the CPU (a few µs of checks
    on a ~60 µs call; a wrong layout would read past the data)."""
    for t in tensors:
        if t.dtype != th.float32 or not t.is_cpu or not t.is_contiguous():
            return False
    return True


def fused_forward(z: th.Tensor, weight: th.Tensor, bias: th.Tensor, keep: bool = True,
                  linear_bias: th.Tensor | None = None):
    """relu(layer_norm(z + linear_bias) · weight + bias) of z [S, B, H] with weight, bias and
    the optional linear_bias [S, H] (added to z in place): (out, normed, rstd [S, B, 1]), the
    last two None unless `keep`."""
    stack, rows, width = z.shape
    lb = () if linear_bias is None else (linear_bias,)
    if not (_dense(z, weight, bias, *lb)
            and all(t.shape == (stack, width) for t in (weight, bias, *lb))):
        raise ValueError(f"fused LayerNorm: z {tuple(z.shape)}, weight {tuple(weight.shape)}, "
                         f"bias {tuple(bias.shape)} are not contiguous float32 [S, B, H], [S, H]")
    if keep:
        out, normed = th.empty(2, stack, rows, width).unbind(0)
        rstd = th.empty(stack, rows, 1)
        kept = normed.data_ptr(), rstd.data_ptr()
    else:
        out, normed, rstd, kept = th.empty_like(z), None, None, (0, 0)
    fused_layers().forward(stack, rows, width, LAYER_NORM_EPS, z.data_ptr(),
                           linear_bias.data_ptr() if lb else 0, weight.data_ptr(),
                           bias.data_ptr(), *kept, out.data_ptr())
    return out, normed, rstd


def fused_backward(d: th.Tensor, out: th.Tensor, normed: th.Tensor, rstd: th.Tensor,
                   weight: th.Tensor, grads: tuple[th.Tensor, th.Tensor] | None) -> th.Tensor:
    """The gradient at z from the one at `out` of `fused_forward`; the affine part's weight and
    bias gradients [S, H] written into `grads` when given."""
    stack, rows, width = d.shape
    tensors = (d, out, normed, rstd, weight, *(grads or ()))
    if not (_dense(*tensors) and out.shape == normed.shape == d.shape
            and rstd.shape == (stack, rows, 1) and weight.shape == (stack, width)
            and all(g.shape == (stack, width) for g in grads or ())):
        raise ValueError("fused LayerNorm backward: shapes or layouts do not match "
                         f"{[tuple(t.shape) for t in tensors]}")
    d_in = th.empty_like(d)
    fused_layers().backward(stack, rows, width, d.data_ptr(), out.data_ptr(), normed.data_ptr(),
                            rstd.data_ptr(), weight.data_ptr(), d_in.data_ptr(),
                            grads[0].data_ptr() if grads else 0,
                            grads[1].data_ptr() if grads else 0)
    return d_in


@dataclass
class CriticPass:
    """What a critic forward pass keeps for its backward pass."""
    inputs: list[th.Tensor]  # each layer's input (the first: the critic input)
    normed: list[th.Tensor]  # LayerNorm's output before its affine part
    rstd: list[th.Tensor]  # LayerNorm's 1/std (its backward needs no mean)
    out: th.Tensor  # [2N, B, 1]


def critic_forward(weights, biases, norm_w, norm_b, x: th.Tensor, keep: bool = True):
    """Q-values [2N, B, 1] of the stacked critics at inputs x [2N, B, in] (Linear → LayerNorm
    → ReLU per hidden layer when norm weights are given, Linear → ReLU otherwise)."""
    last = len(weights) - 1
    inputs, normed, rstds = [x], [], []
    fused = bool(norm_w) and fused_layers() is not None
    for layer, (w, b) in enumerate(zip(weights, biases)):
        if fused and layer < last:  # the fused layer adds the bias (no copy of it into z)
            x, y, rstd = fused_forward(th.bmm(x, w.transpose(1, 2)), norm_w[layer],
                                       norm_b[layer], keep, linear_bias=b)
            if keep:
                normed.append(y)
                rstds.append(rstd)
            inputs.append(x)
            continue
        z = th.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2))
        if layer == last:
            break
        if norm_w:
            y, _, rstd = layer_norm(z)
            if keep:
                normed.append(y)
                rstds.append(rstd)
            z = th.addcmul(norm_b[layer].unsqueeze(1), y, norm_w[layer].unsqueeze(1))
        x = th.relu(z)
        inputs.append(x)
    return CriticPass(inputs, normed, rstds, z) if keep else z


def critic_backward(weights, norm_w, cache: CriticPass, d_out: th.Tensor,
                    grads: tuple[list, list, list, list] | None = None,
                    input_columns: slice | None = None) -> th.Tensor | None:
    """Back-propagate d_out [2N, B, 1] through the critics: the weight gradients into `grads`
    (weights, biases, norm weights, norm biases; views written in place) when given, and the
    gradient with respect to the input columns `input_columns` when asked for."""
    gw, gb, gnw, gnb = grads if grads is not None else (None, None, None, None)
    last = len(weights) - 1
    d = d_out
    for layer in range(last, -1, -1):
        x = cache.inputs[layer]
        if layer < last and norm_w and fused_layers() is not None:
            d = fused_backward(d, cache.inputs[layer + 1], cache.normed[layer],
                               cache.rstd[layer], norm_w[layer],
                               (gnw[layer], gnb[layer]) if grads is not None else None)
        elif layer < last:
            d = _relu_backward(d, cache.inputs[layer + 1], 0)
            if norm_w:
                if grads is not None:
                    th.sum(d * cache.normed[layer], dim=1, out=gnw[layer])
                    th.sum(d, dim=1, out=gnb[layer])
                d = layer_norm_backward(d * norm_w[layer].unsqueeze(1), cache.normed[layer],
                                        cache.rstd[layer])
        if grads is not None:
            th.bmm(d.transpose(1, 2), x, out=gw[layer])
            th.sum(d, dim=1, out=gb[layer])
        if layer > 0:
            w = weights[layer]
            d = d * w if w.shape[1] == 1 else th.bmm(d, w)  # [2N,B,1]·[2N,1,H]: a broadcast
        elif input_columns is not None:
            # The column slice made contiguous first (a copy of [2N, H, A]): bmm on the strided
            # slice took 60-70 µs here, on the copy a few.
            return th.bmm(d, weights[0][:, :, input_columns].contiguous())
    return None


# ---------------------------------------------------------------------------- actors
@dataclass
class ActorPass:
    inputs: list[th.Tensor]  # each layer's input (the first: the masked observation)
    log_std_raw: th.Tensor  # before the clamp
    std: th.Tensor
    action: th.Tensor  # tanh of the Gaussian sample, masked to each agent's action size
    log_prob: th.Tensor  # [N, B, 1]


def actor_forward(weights, biases, mu_w, mu_b, ls_w, ls_b, x: th.Tensor, noise: th.Tensor,
                  act_mask: th.Tensor) -> ActorPass:
    """Squashed-Gaussian actions and log-probabilities of the stacked actors at x [N, B, in]
    with standard normal `noise` [N, B, A] (SB3's Actor and SquashedDiagGaussian)."""
    inputs = [x]
    for w, b in zip(weights, biases):
        x = th.relu(th.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2)))
        inputs.append(x)
    mean = th.baddbmm(mu_b.unsqueeze(1), x, mu_w.transpose(1, 2))
    log_std_raw = th.baddbmm(ls_b.unsqueeze(1), x, ls_w.transpose(1, 2))
    log_std = th.clamp(log_std_raw, LOG_STD_MIN, LOG_STD_MAX)
    std = th.exp(log_std)
    action = th.tanh(th.addcmul(mean, std, noise))
    # Normal log-density of the Gaussian sample, minus tanh's log-Jacobian, real dims only.
    log_prob = -0.5 * noise ** 2 - log_std - HALF_LOG_2PI - th.log(1 - action ** 2 + SQUASH_EPS)
    log_prob = (log_prob * act_mask).sum(dim=2, keepdim=True)
    return ActorPass(inputs, log_std_raw, std, action * act_mask, log_prob)


def actor_backward(weights, mu_w, ls_w, cache: ActorPass, rows: slice, noise: th.Tensor,
                   d_action: th.Tensor, d_log_prob: th.Tensor, act_mask: th.Tensor,
                   grads: tuple[list, list, th.Tensor, th.Tensor, th.Tensor, th.Tensor]) -> None:
    """Gradients of a loss Σ d_action·action + Σ d_log_prob·log_prob over the batch rows
    `rows` of `cache` into `grads` (hidden weights, hidden biases, mean head weight and bias,
    log-std head weight and bias; views written in place)."""
    gw, gb, gmu_w, gmu_b, gls_w, gls_b = grads
    d_mean, d_log_std = _squash_backward(cache, rows, noise, d_action, d_log_prob, act_mask)
    h = cache.inputs[-1][:, rows]
    th.bmm(d_mean.transpose(1, 2), h, out=gmu_w)
    th.sum(d_mean, dim=1, out=gmu_b)
    th.bmm(d_log_std.transpose(1, 2), h, out=gls_w)
    th.sum(d_log_std, dim=1, out=gls_b)
    d = th.baddbmm(th.bmm(d_mean, mu_w), d_log_std, ls_w)
    for layer in range(len(weights) - 1, -1, -1):
        d = _relu_backward(d, cache.inputs[layer + 1][:, rows], 0)
        th.bmm(d.transpose(1, 2), cache.inputs[layer][:, rows], out=gw[layer])
        th.sum(d, dim=1, out=gb[layer])
        if layer > 0:
            d = th.bmm(d, weights[layer])


def _squash_backward(cache: ActorPass, rows: slice, noise: th.Tensor, d_action: th.Tensor,
                     d_log_prob: th.Tensor, act_mask: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The gradients at the Gaussian's mean and log-std [N, R, A] from those at the action and
    at log π (d_log_prob [N, 1, 1]), over the first R rows of the actor pass."""
    fused = fused_layers()
    n, stride, width = cache.action.shape
    rows_n = d_action.shape[1]  # the C pass reads the first rows_n rows of every [N, ·, A]
    if (fused is not None and rows.start in (None, 0) and rows.step in (None, 1)
            and rows.stop in (None, rows_n) and d_action.shape == (n, rows_n, width)
            and cache.std.shape == cache.log_std_raw.shape == cache.action.shape
            and noise.shape == (n, rows_n, width) and noise.stride() == (stride * width, width, 1)
            and d_log_prob.numel() == n and act_mask.numel() == n * width
            and _dense(cache.action, cache.std, cache.log_std_raw, d_action, d_log_prob,
                       act_mask)):
        d_mean, d_log_std = th.empty(2, *d_action.shape).unbind(0)
        fused.actor_grads(n, rows_n, width, stride, LOG_STD_MIN, LOG_STD_MAX,
                          SQUASH_EPS, cache.action.data_ptr(), cache.std.data_ptr(),
                          cache.log_std_raw.data_ptr(), noise.data_ptr(), d_action.data_ptr(),
                          d_log_prob.data_ptr(), act_mask.data_ptr(), d_mean.data_ptr(),
                          d_log_std.data_ptr())
        return d_mean, d_log_std
    # The torch twin (MODBOT_NATIVE=0, or another layout).
    action = cache.action[:, rows]
    one_minus_a2 = 1 - action ** 2
    # d log_prob / d action = 2a / (1 − a² + ε) (tanh's log-Jacobian); d action / d gaussian
    # = 1 − a²; the Gaussian's own density term has no gradient under the reparametrization.
    d_gauss = (d_action + d_log_prob * 2 * action / (one_minus_a2 + SQUASH_EPS)) * one_minus_a2
    d_mean = d_gauss * act_mask
    raw = cache.log_std_raw[:, rows]
    inside = (raw >= LOG_STD_MIN) & (raw <= LOG_STD_MAX)  # the clamp's gradient
    d_log_std = (d_mean * cache.std[:, rows] * noise - d_log_prob * act_mask) * inside
    return d_mean, d_log_std


def critic_targets(next_q: th.Tensor, next_log_prob: th.Tensor, ent_coef: th.Tensor,
                   rew: th.Tensor, done: th.Tensor, q: th.Tensor, gamma: float,
                   clamp: float | None) -> tuple[th.Tensor, th.Tensor]:
    """SAC's bootstrapped target y = r + (1 − d)·γ·(min(Q'1, Q'2) − α·log π(a'|s')) for N agents
    of two critics each (the target critics' Q' [2N, B, 1] clamped to ±clamp first when given).
    Returns the critics' loss gradient (q − y) / B at each Q-value [2N, B, 1] and SB3's critic
    loss 0.5 · Σ_critics mean_B (q − y)² per agent [N]."""
    n2, batch_size, _ = q.shape
    n = n2 // 2
    fused = fused_layers()
    if (fused is not None and next_log_prob.shape == (n, batch_size, 1)
            and next_log_prob.stride()[1:] == (1, 1) and next_log_prob.dtype == th.float32
            and next_q.shape == q.shape and ent_coef.numel() == n
            and rew.shape == done.shape == (n, batch_size, 1)
            and _dense(next_q, ent_coef, rew, done, q)):
        error = th.empty(n, 2, batch_size, 1)
        fused.critic_targets(n, batch_size, next_log_prob.stride(0), float(gamma),
                             -1.0 if clamp is None else float(clamp), next_q.data_ptr(),
                             next_log_prob.data_ptr(), ent_coef.data_ptr(), rew.data_ptr(),
                             done.data_ptr(), q.data_ptr(), error.data_ptr())
    else:  # the torch twin (MODBOT_NATIVE=0, or another layout)
        if clamp is not None:
            next_q = next_q.clamp(-clamp, clamp)
        next_q = th.minimum(*next_q.view(n, 2, batch_size, 1).unbind(1))  # min(dim): 7× slower
        target_q = rew + (1 - done) * gamma * (next_q - ent_coef * next_log_prob)
        error = q.view(n, 2, batch_size, 1) - target_q.unsqueeze(1)
    # SB3's loss is 0.5 · Σ over the two critics of the batch-mean squared error, per agent;
    # its gradient with respect to each Q-value is (q − y) / B.
    loss = 0.5 * (error ** 2).mean(dim=(2, 3)).sum(dim=1)
    return (error / batch_size).view(2 * n, batch_size, 1), loss
