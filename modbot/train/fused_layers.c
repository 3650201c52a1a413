/* Fused passes of the stacked SAC update, as a CPython extension (modbot/train/sac_math.py calls
 * them on torch tensors' data): the critics' LayerNorm → affine → ReLU, forward and backward,
 * each one pass over memory (below); and, further down, the bootstrapped target with the
 * critics' errors and the squashed Gaussian's backward, written in torch's order of operations
 * so that they give its numbers bit for bit; and last the batch itself, gathered from the
 * replay buffers and normalized (NumPy's numbers, bit for bit).
 *
 * Why: in the stacked SAC update (2×64 LayerNorm critics, batch 256) these layers were 9 torch
 * operations forward and 12 backward (sac_math.py's twin), each a full pass over a [2N, B, H]
 * tensor (10-25 µs apiece on one core here), about a fifth of a gradient step. Row by row, a
 * row of H values stays in cache between its mean, its variance and its output.
 *
 * Shapes (every array C-contiguous float32; the caller, sac_math.fused_*, checks):
 *   z, normed, out, d, d_in: [S, B, H] (S stacked critics, B rows, H units)
 *   weight, bias, g_weight, g_bias: [S, H] (LayerNorm's affine part, one per critic)
 *   rstd: [S, B]
 *
 * forward:  normed = (z − mean) · rstd, rstd = 1/√(var + ε) (biased variance, as nn.LayerNorm)
 *           out = max(normed · weight + bias, 0)
 * backward: dp = d where out > 0, else 0 (ReLU's)
 *           g_weight = Σ_rows dp · normed, g_bias = Σ_rows dp (when asked for)
 *           dh = dp · weight
 *           d_in = (dh − mean(dh) − normed · mean(dh · normed)) · rstd
 *
 * Row sums run in float32 partial sums added in double, the affine gradients accumulate row by
 * row in float32 (as torch's sum over the batch): the results equal torch's float32 operations
 * to rounding (~1e-7 relative), not bit for bit (tests/test_stacked_sac.py).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static int read_ints(PyObject *const *args, Py_ssize_t n, long long *out) {
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyLong_AsLongLong(args[i]);
        if (out[i] == -1 && PyErr_Occurred()) return -1;
    }
    return 0;
}

#define PTR(v) ((float *)(uintptr_t)(v))
/* Rows are walked 4 values at a time with GCC's and Clang's vector extensions (any architecture;
 * the compiler's own vectorizer left these loops scalar or stalled on store forwarding), the
 * few values past the last multiple of 4 one by one. Sums keep 4-wide float32 partial sums,
 * added in double at the end: a strict left-to-right sum cannot be vectorized without
 * -ffast-math. */
typedef float v4 __attribute__((vector_size(16)));
typedef int i4 __attribute__((vector_size(16)));

static inline v4 load4(const float *p) {
    v4 v;
    memcpy(&v, p, sizeof v);  /* unaligned-safe; one load */
    return v;
}
static inline void store4(float *p, v4 v) { memcpy(p, &v, sizeof v); }
static inline v4 keep_where(v4 value, i4 mask) { return (v4)((i4)value & mask); }
static inline double total4(v4 a) { return ((double)a[0] + a[1]) + ((double)a[2] + a[3]); }

/* forward(S, B, H, eps, z, linear_bias, weight, bias, normed, rstd, out); normed and rstd may be
 * 0 (not kept). linear_bias [S, H], when not 0, is the preceding Linear layer's bias, added to z
 * in place first (the caller's product then needs no copy of the bias into its output). */
static PyObject *forward(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError,
                        "forward(S, B, H, eps, z, linear_bias, weight, bias, normed, rstd, out)");
        return NULL;
    }
    long long dims[3], ptrs[7];
    if (read_ints(args, 3, dims) < 0) return NULL;
    const double eps = PyFloat_AsDouble(args[3]);
    if (eps == -1.0 && PyErr_Occurred()) return NULL;
    if (read_ints(args + 4, 7, ptrs) < 0) return NULL;
    const long long S = dims[0], B = dims[1], H = dims[2], H4 = H - H % 4;
    float *z = PTR(ptrs[0]);
    const float *linear_bias = PTR(ptrs[1]), *weight = PTR(ptrs[2]), *bias = PTR(ptrs[3]);
    float *normed = PTR(ptrs[4]), *rstd_out = PTR(ptrs[5]), *out = PTR(ptrs[6]);
    const v4 zero = {0};
    Py_BEGIN_ALLOW_THREADS
    for (long long s = 0; s < S; s++) {
        const float *w = weight + s * H, *b = bias + s * H;
        for (long long r = 0; r < B; r++) {
            const long long row = s * B + r;
            float *x = z + row * H;
            if (linear_bias) {
                const float *lb = linear_bias + s * H;
                for (long long h = 0; h < H4; h += 4) store4(x + h, load4(x + h) + load4(lb + h));
                for (long long h = H4; h < H; h++) x[h] += lb[h];
            }
            float *o = out + row * H, *n = normed ? normed + row * H : o;
            /* Four partial sums of four: one would be a chain of dependent adds. */
            v4 a0 = zero, a1 = zero, a2 = zero, a3 = zero;
            long long h = 0;
            for (; h + 16 <= H; h += 16) {
                a0 += load4(x + h), a1 += load4(x + h + 4);
                a2 += load4(x + h + 8), a3 += load4(x + h + 12);
            }
            for (; h < H4; h += 4) a0 += load4(x + h);
            double sum = total4((a0 + a1) + (a2 + a3));
            for (; h < H; h++) sum += x[h];
            const float mean = (float)(sum / H);
            a0 = a1 = a2 = a3 = zero;
            for (h = 0; h + 16 <= H; h += 16) {  /* centered values, kept in n for now */
                const v4 c0 = load4(x + h) - mean, c1 = load4(x + h + 4) - mean,
                         c2 = load4(x + h + 8) - mean, c3 = load4(x + h + 12) - mean;
                store4(n + h, c0), store4(n + h + 4, c1);
                store4(n + h + 8, c2), store4(n + h + 12, c3);
                a0 += c0 * c0, a1 += c1 * c1, a2 += c2 * c2, a3 += c3 * c3;
            }
            for (; h < H4; h += 4) {
                const v4 c = load4(x + h) - mean;
                store4(n + h, c);
                a0 += c * c;
            }
            double sq = total4((a0 + a1) + (a2 + a3));
            for (; h < H; h++) {
                n[h] = x[h] - mean;
                sq += (double)n[h] * n[h];
            }
            const float rstd = (float)(1.0 / sqrt(sq / H + eps));
            for (long long h = 0; h < H4; h += 4) {
                const v4 y = load4(n + h) * rstd;
                if (normed) store4(n + h, y);
                const v4 v = y * load4(w + h) + load4(b + h);
                store4(o + h, keep_where(v, v > zero));
            }
            for (long long h = H4; h < H; h++) {
                const float y = n[h] * rstd;
                if (normed) n[h] = y;
                const float v = y * w[h] + b[h];
                o[h] = v > 0.0f ? v : 0.0f;
            }
            if (rstd_out) rstd_out[row] = rstd;
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* backward(S, B, H, d, out, normed, rstd, weight, d_in, g_weight, g_bias); the two gradients
 * of the affine part may be 0 (not asked for). */
static PyObject *backward(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError,
                        "backward(S, B, H, d, out, normed, rstd, weight, d_in, g_weight, g_bias)");
        return NULL;
    }
    long long dims[3], ptrs[8];
    if (read_ints(args, 3, dims) < 0 || read_ints(args + 3, 8, ptrs) < 0) return NULL;
    const long long S = dims[0], B = dims[1], H = dims[2], H4 = H - H % 4;
    const float *d = PTR(ptrs[0]), *out = PTR(ptrs[1]), *normed = PTR(ptrs[2]),
                *rstd = PTR(ptrs[3]), *weight = PTR(ptrs[4]);
    float *d_in = PTR(ptrs[5]), *g_weight = PTR(ptrs[6]), *g_bias = PTR(ptrs[7]);
    const int grads = g_weight && g_bias;
    const v4 zero = {0};
    Py_BEGIN_ALLOW_THREADS
    for (long long s = 0; s < S; s++) {
        const float *w = weight + s * H;
        float *gw = grads ? g_weight + s * H : NULL, *gb = grads ? g_bias + s * H : NULL;
        if (grads)
            for (long long h = 0; h < H; h++) gw[h] = gb[h] = 0.0f;
        for (long long r = 0; r < B; r++) {
            const long long base = (s * B + r) * H;
            const float *dr = d + base, *orow = out + base, *xr = normed + base;
            float *dh = d_in + base;  /* dp · weight first, the gradient at z below */
            v4 acc_d = zero, acc_dx = zero;
            for (long long h = 0; h < H4; h += 4) {
                const v4 dp = keep_where(load4(dr + h), load4(orow + h) > zero);
                const v4 x = load4(xr + h);
                if (grads) {
                    store4(gw + h, load4(gw + h) + dp * x);
                    store4(gb + h, load4(gb + h) + dp);
                }
                const v4 v = dp * load4(w + h);
                store4(dh + h, v);
                acc_d += v;
                acc_dx += v * x;
            }
            double sum_d = total4(acc_d), sum_dx = total4(acc_dx);
            for (long long h = H4; h < H; h++) {
                const float dp = orow[h] > 0.0f ? dr[h] : 0.0f;
                if (grads) {
                    gw[h] += dp * xr[h];
                    gb[h] += dp;
                }
                dh[h] = dp * w[h];
                sum_d += dh[h];
                sum_dx += (double)dh[h] * xr[h];
            }
            const float mean_d = (float)(sum_d / H), mean_dx = (float)(sum_dx / H);
            const float k = rstd[s * B + r];
            for (long long h = 0; h < H4; h += 4)
                store4(dh + h, ((load4(dh + h) - mean_d) - load4(xr + h) * mean_dx) * k);
            for (long long h = H4; h < H; h++) dh[h] = ((dh[h] - mean_d) - xr[h] * mean_dx) * k;
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* critic_targets(N, B, lp_stride, gamma, clamp, next_q, next_log_prob, ent_coef, rew, done, q,
 * error): SAC's bootstrapped target for N agents of two critics each and the critics' errors,
 * one pass (stacked_sac.py's torch twin is a dozen operations on [N, B, 1] tensors):
 *   y     = rew + (1 − done) · γ · (min(Q'1, Q'2) − α · log π(a'|s'))   (Q' clamped to ±clamp
 *           first when clamp ≥ 0)
 *   error = q − y   for each of the agent's two critics
 * in torch's order of operations, so the same numbers. next_q, q, error: [2N, B]; rew, done:
 * [N, B]; ent_coef: [N]; next_log_prob: agent i's row b at next_log_prob[i · lp_stride + b] (a
 * slice of the actor pass's [N, 2B] values). The loss stays torch's (its float32 sum). */
static PyObject *critic_targets(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "critic_targets(N, B, lp_stride, gamma, clamp, next_q, "
                                         "next_log_prob, ent_coef, rew, done, q, error)");
        return NULL;
    }
    long long dims[3], ptrs[7];
    if (read_ints(args, 3, dims) < 0 || read_ints(args + 5, 7, ptrs) < 0) return NULL;
    const double gamma_d = PyFloat_AsDouble(args[3]), clamp_d = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) return NULL;
    const long long N = dims[0], B = dims[1], lp_stride = dims[2];
    const float gamma = (float)gamma_d, clamp = (float)clamp_d;
    const float *next_q = PTR(ptrs[0]), *next_lp = PTR(ptrs[1]), *ent = PTR(ptrs[2]),
                *rew = PTR(ptrs[3]), *done = PTR(ptrs[4]), *q = PTR(ptrs[5]);
    float *error = PTR(ptrs[6]);
    Py_BEGIN_ALLOW_THREADS
    for (long long i = 0; i < N; i++) {
        const float *q1n = next_q + 2 * i * B, *q2n = q1n + B, *q1 = q + 2 * i * B, *q2 = q1 + B;
        float *e1 = error + 2 * i * B, *e2 = e1 + B;
        for (long long b = 0; b < B; b++) {
            float a = q1n[b], c = q2n[b];
            if (clamp_d >= 0.0) {
                a = a < -clamp ? -clamp : (a > clamp ? clamp : a);
                c = c < -clamp ? -clamp : (c > clamp ? clamp : c);
            }
            const float soft = (c < a ? c : a) - ent[i] * next_lp[i * lp_stride + b];
            const float y = rew[i * B + b] + ((1.0f - done[i * B + b]) * gamma) * soft;
            e1[b] = q1[b] - y, e2[b] = q2[b] - y;
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* actor_grads(N, R, A, rows_stride, lo, hi, eps, action, std, raw, noise, d_action, d_log_prob,
 * mask, d_mean, d_log_std): the squashed Gaussian's backward from the gradients at the action
 * [N, R, A] and at log π ([N] values, one per agent), to its mean and log-std, one pass
 * (sac_math.actor_backward's torch twin: some twenty operations):
 *   d_gauss   = (d_action + d_lp · 2a / (1 − a² + ε)) · (1 − a²)
 *   d_mean    = d_gauss · mask
 *   d_log_std = (d_mean · std · noise − d_lp · mask) · [lo ≤ raw ≤ hi]
 * action, std, raw, noise: agent i's row r at [(i · rows_stride + r) · A] (the first R rows of
 * the actor pass's [N, rows_stride, A]); d_action, d_mean, d_log_std: [N, R, A]; mask [N, A]. */
static PyObject *actor_grads(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 16) {
        PyErr_SetString(PyExc_TypeError, "actor_grads(N, R, A, rows_stride, lo, hi, eps, action, "
                                         "std, raw, noise, d_action, d_log_prob, mask, d_mean, "
                                         "d_log_std)");
        return NULL;
    }
    long long dims[4], ptrs[9];
    if (read_ints(args, 4, dims) < 0 || read_ints(args + 7, 9, ptrs) < 0) return NULL;
    const double lo_d = PyFloat_AsDouble(args[4]), hi_d = PyFloat_AsDouble(args[5]),
                 eps_d = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    const long long N = dims[0], R = dims[1], A = dims[2], stride = dims[3];
    const float lo = (float)lo_d, hi = (float)hi_d, eps = (float)eps_d;
    const float *action = PTR(ptrs[0]), *std = PTR(ptrs[1]), *raw = PTR(ptrs[2]),
                *noise = PTR(ptrs[3]), *d_action = PTR(ptrs[4]), *d_lp = PTR(ptrs[5]),
                *mask = PTR(ptrs[6]);
    float *d_mean = PTR(ptrs[7]), *d_log_std = PTR(ptrs[8]);
    Py_BEGIN_ALLOW_THREADS
    for (long long i = 0; i < N; i++) {
        const float k = d_lp[i], *m = mask + i * A;
        for (long long r = 0; r < R; r++) {
            const long long src = (i * stride + r) * A, dst = (i * R + r) * A;
            for (long long j = 0; j < A; j++) {
                const float a = action[src + j], one_minus_a2 = 1.0f - a * a;
                const float gauss = (d_action[dst + j] + k * 2.0f * a / (one_minus_a2 + eps))
                                    * one_minus_a2;
                const float dm = gauss * m[j];
                const float x = raw[src + j];
                d_mean[dst + j] = dm;
                d_log_std[dst + j] = (x >= lo && x <= hi)
                                         ? dm * std[src + j] * noise[src + j] - k * m[j] : 0.0f;
            }
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* gather_transitions(count, upper, obs_w, act_w, obs_stride, act_stride, rows, src_obs, src_next,
 * src_act, src_rew, src_done, src_timeout, dst_obs, dst_next, dst_act, dst_rew, dst_done): the
 * sampled rows of one replay buffer (SB3's layout: [capacity, 1, ·] float32) into one agent's
 * part of the stacked batch, in one call (stacked_sac.sample's NumPy twin: fancy indexing into a
 * temporary, then a copy, for each of five fields):
 *   dst_obs[r · obs_stride + j] = src_obs[rows[r] · obs_w + j]   (j < obs_w; next and actions
 *   alike), dst_rew[r] = src_rew[rows[r]], dst_done[r] = done · (1 − timeout) at rows[r].
 * rows: int64, each checked to lie in [0, upper) before anything is read. */
static PyObject *gather_transitions(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 18) {
        PyErr_SetString(PyExc_TypeError,
                        "gather_transitions(count, upper, obs_w, act_w, obs_stride, act_stride, "
                        "rows, src_obs, src_next, src_act, src_rew, src_done, src_timeout, "
                        "dst_obs, dst_next, dst_act, dst_rew, dst_done)");
        return NULL;
    }
    long long dims[6], ptrs[12];
    if (read_ints(args, 6, dims) < 0 || read_ints(args + 6, 12, ptrs) < 0) return NULL;
    const long long count = dims[0], upper = dims[1], obs_w = dims[2], act_w = dims[3],
                    obs_stride = dims[4], act_stride = dims[5];
    const int64_t *rows = (const int64_t *)(uintptr_t)ptrs[0];
    for (long long r = 0; r < count; r++) {
        if (rows[r] < 0 || rows[r] >= upper) {
            PyErr_Format(PyExc_IndexError, "row %lld outside the buffer's %lld rows",
                         (long long)rows[r], upper);
            return NULL;
        }
    }
    const float *src_obs = PTR(ptrs[1]), *src_next = PTR(ptrs[2]), *src_act = PTR(ptrs[3]),
                *src_rew = PTR(ptrs[4]), *src_done = PTR(ptrs[5]), *src_timeout = PTR(ptrs[6]);
    float *dst_obs = PTR(ptrs[7]), *dst_next = PTR(ptrs[8]), *dst_act = PTR(ptrs[9]),
          *dst_rew = PTR(ptrs[10]), *dst_done = PTR(ptrs[11]);
    Py_BEGIN_ALLOW_THREADS
    for (long long r = 0; r < count; r++) {
        const long long k = rows[r];
        memcpy(dst_obs + r * obs_stride, src_obs + k * obs_w, obs_w * sizeof(float));
        memcpy(dst_next + r * obs_stride, src_next + k * obs_w, obs_w * sizeof(float));
        memcpy(dst_act + r * act_stride, src_act + k * act_w, act_w * sizeof(float));
        dst_rew[r] = src_rew[k];
        dst_done[r] = src_done[k] * (1.0f - src_timeout[k]);
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* normalize_columns(N, B, W, stride, x, mean, std, bound): the stacked batch's observation
 * columns normalized in place, x ← clip((x − mean) / std, −bound, bound) for the first W of
 * every row's `stride` values, with agent i's statistics at mean[i · stride + j] (float64, as
 * NumPy computes it from the float32 batch, NaN kept as NumPy's clip keeps it), stored back as
 * float32 (stacked_sac._normalize's twin: six NumPy passes over the batch). */
static PyObject *normalize_columns(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "normalize_columns(N, B, W, stride, x, mean, std, bound)");
        return NULL;
    }
    long long dims[4], ptrs[4];
    if (read_ints(args, 4, dims) < 0 || read_ints(args + 4, 4, ptrs) < 0) return NULL;
    const long long N = dims[0], B = dims[1], W = dims[2], stride = dims[3];
    float *x = PTR(ptrs[0]);
    const double *mean = (const double *)(uintptr_t)ptrs[1],
                 *std = (const double *)(uintptr_t)ptrs[2],
                 *bound = (const double *)(uintptr_t)ptrs[3];
    Py_BEGIN_ALLOW_THREADS
    for (long long i = 0; i < N; i++) {
        const double *m = mean + i * stride, *s = std + i * stride, *c = bound + i * stride;
        for (long long b = 0; b < B; b++) {
            float *row = x + (i * B + b) * stride;
            for (long long j = 0; j < W; j++) {
                double y = ((double)row[j] - m[j]) / s[j];
                const double lo = -c[j], hi = c[j];
                if (y == y) {  /* NumPy's clip: max with lo, then min with hi; NaN stays */
                    y = y > lo ? y : lo;
                    y = y < hi ? y : hi;
                }
                row[j] = (float)y;
            }
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"forward", (PyCFunction)(void (*)(void))forward, METH_FASTCALL,
     "LayerNorm → affine → ReLU of [S, B, H] float32 data, one pass per row."},
    {"backward", (PyCFunction)(void (*)(void))backward, METH_FASTCALL,
     "The gradient through ReLU, the affine part and LayerNorm, one pass per row."},
    {"critic_targets", (PyCFunction)(void (*)(void))critic_targets, METH_FASTCALL,
     "SAC's bootstrapped targets and the critics' errors, one pass."},
    {"actor_grads", (PyCFunction)(void (*)(void))actor_grads, METH_FASTCALL,
     "The squashed Gaussian's backward to its mean and log-std, one pass."},
    {"gather_transitions", (PyCFunction)(void (*)(void))gather_transitions, METH_FASTCALL,
     "A replay buffer's sampled rows into the stacked batch, one call."},
    {"normalize_columns", (PyCFunction)(void (*)(void))normalize_columns, METH_FASTCALL,
     "The stacked batch's observation columns normalized in place, one pass."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "modbot_fused_layers", "modbot's SAC update: fused passes.", -1,
    methods};

PyMODINIT_FUNC PyInit_modbot_fused_layers(void) { return PyModule_Create(&module_def); }
