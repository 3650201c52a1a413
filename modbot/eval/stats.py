"""Evaluation stage: the statistics of outcomes over training seeds (the study report's
comparisons of experiments, the fault sweeps' seed-level comparisons).

The statistics come from scipy.stats where it has them (the permutation test, the binomial
test, t and noncentral t quantiles); what it lacks is here: Holm's adjustment, the power of a
comparison over seeds, the area under a success curve. An exact permutation test on mean ranks (the Mann–Whitney U test, exact, with mid-ranks for
ties), two-sided. Censored values (a run that never reached the goal within its budget) are
+inf: worse than every observed value, tied with each other. No normality assumption, valid at
the handful of seeds a study has; the smallest p-value a test can give (given the ties it has)
is stated beside it, because at n = 3 against 3 no outcome can reach p < 0.1.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np


TIED = "every value tied"  # rank_test's method where one value holds in every seed of both


def rank_test(a: list[float], b: list[float], max_exact: int = 200_000, draws: int = 100_000
              ) -> dict[str, Any]:
    """Two-sided exact (or, above `max_exact` splits, Monte-Carlo with a fixed seed)
    permutation test of mean ranks of `a` against `b`: scipy's `permutation_test` on the
    pooled mid-ranks (`rankdata`), with |mean rank of a − mean rank of b| as the statistic, so
    that the two tails are those of the statistic itself, also where ties make the null
    distribution asymmetric."""
    from scipy import stats

    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    n, m = len(a_), len(b_)
    if n == 0 or m == 0:
        return {"p": None, "min_p": None, "n": (n, m), "method": "no data"}
    ranks = stats.rankdata(np.concatenate([a_, b_]))  # +inf ties with +inf: censored runs
    splits = math.comb(n + m, n)
    if (ranks == ranks[0]).all():  # one value in every seed of both (all 0 %, none reached)
        return {"p": 1.0, "min_p": 1.0, "n": (n, m), "method": TIED}
    if min(n, m) < 2:
        # scipy's permutation_test needs two values per sample; with one, enumerate the
        # n + m splits (which value is the lone one) here.
        def gap(chosen: tuple[int, ...]) -> float:
            inside = np.zeros(n + m, bool)
            inside[list(chosen)] = True
            return abs(float(ranks[inside].mean() - ranks[~inside].mean()))

        null = np.array([gap(c) for c in itertools.combinations(range(n + m), n)])
        observed = gap(tuple(range(n)))
        return {"p": float((null >= observed - 1e-9).mean()),
                "min_p": float((null >= null.max() - 1e-9).mean()), "n": (n, m),
                "method": f"exact over {splits} splits"}
    exact = splits <= max_exact
    result = stats.permutation_test(
        (ranks[:n], ranks[n:]), lambda x, y, axis: np.abs(x.mean(axis) - y.mean(axis)),
        permutation_type="independent", vectorized=True, alternative="greater",
        n_resamples=np.inf if exact else draws, random_state=0)
    null = result.null_distribution
    if exact:
        # The smallest p any outcome with these ranks could give: that of the most extreme
        # split. 2 / splits without ties; ties can make the two extremes differ (then one of
        # them alone is as extreme, 1 / splits) or merge several splits into the extreme one.
        min_p = float((null >= null.max() - 1e-9).mean())
        method = f"exact over {splits} splits"
    else:
        min_p = 2.0 / splits  # without ties; far below any α at these sizes
        method = f"Monte-Carlo, {draws} permutations"
    return {"p": float(result.pvalue), "min_p": min(1.0, min_p), "n": (n, m), "method": method}


def verdict(test: dict[str, Any], alpha: float = 0.05) -> str:
    n, m = test["n"]
    if test["p"] is None:
        return "no data"
    if test["p"] <= alpha:
        return f"difference detected (p = {test['p']:.3f} ≤ {alpha})"
    if test.get("method") == TIED:  # not a matter of too few seeds
        return (f"no difference: every seed of both arms has the same value (n = {n} vs {m}); "
                "this measure cannot tell them apart")
    if test["min_p"] > alpha:
        return (f"no difference detectable at n = {n} vs {m}: even the most extreme outcome "
                f"gives p = {test['min_p']:.3f} > {alpha} (p = {test['p']:.3f})")
    return f"no difference detected at n = {n} vs {m} (p = {test['p']:.3f})"


def sign_test(wins: int, losses: int) -> dict[str, Any]:
    """Paired yes/no outcomes (e.g. "held ≥ 80 %" of two policies in the same run): the exact
    two-sided sign test (McNemar's exact test) over the discordant pairs, `wins` one way and
    `losses` the other, as scipy's `binomtest` at 1/2; ties carry no information and are left
    out. With n discordant pairs the smallest p it can give is 2 / 2^n."""
    from scipy import stats

    n = wins + losses
    if n == 0:
        return {"p": 1.0, "min_p": 1.0, "discordant": (wins, losses)}
    p = stats.binomtest(wins, n, 0.5).pvalue
    return {"p": min(1.0, float(p)), "min_p": min(1.0, 2 / 2 ** n), "discordant": (wins, losses)}


# ---------------------------------------------------------------------------- seed-level figures
def holm(p_values: list[float | None]) -> list[float | None]:
    """Holm's step-down adjustment of a family of p-values (None: no test, left out): the
    adjusted p of the i-th smallest of m is max over j ≤ i of min(1, (m − j + 1) · p_(j)).
    Rejecting where it is ≤ α keeps the family-wise error rate at α."""
    order = sorted((p, i) for i, p in enumerate(p_values) if p is not None)
    m = len(order)
    out: list[float | None] = [None] * len(p_values)
    running = 0.0
    for rank, (p, i) in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p))
        out[i] = running
    return out


def _finite(values) -> np.ndarray | None:
    x = np.asarray(values, float)
    return x if len(x) and np.isfinite(x).all() else None


def mean_interval(values: list[float], level: float = 0.95) -> tuple[float, float, float] | None:
    """The mean of per-seed values and its t-interval over seeds (sample standard deviation,
    n − 1 degrees of freedom): (mean, low, high). None below 2 values or with a censored one."""
    from scipy import stats

    x = _finite(values)
    if x is None or len(x) < 2:
        return None
    half = stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean()), float(x.mean() - half), float(x.mean() + half)


def difference_interval(a: list[float], b: list[float], level: float = 0.95
                        ) -> tuple[float, float, float] | None:
    """mean(a) − mean(b) and its Welch t-interval over seeds (unequal variances): (effect,
    low, high). None with fewer than 2 seeds a side or a censored value (a run that never
    reached the goal has no finite value to average)."""
    from scipy import stats

    x, y = _finite(a), _finite(b)
    if x is None or y is None or len(x) < 2 or len(y) < 2:
        return None
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    effect = float(x.mean() - y.mean())
    if vx + vy == 0:
        return effect, effect, effect
    dof = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
    half = stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(vx + vy)
    return effect, float(effect - half), float(effect + half)


def seeds_for_power(a: list[float], b: list[float], alpha: float = 0.05, power: float = 0.8,
                    limit: int = 10_000) -> int | None:
    """Seeds per arm a two-sided two-sample t-test needs for `power` at level `alpha` if the
    true effect were the one seen (the difference of means over the pooled sample standard
    deviation), from the noncentral t distribution; None where the effect is 0 or undefined,
    `limit` + 1 beyond `limit`. The rank test the report runs needs about 5 % more at normal
    data (its asymptotic efficiency, 3/π)."""
    from scipy import stats

    x, y = _finite(a), _finite(b)
    if x is None or y is None or len(x) < 2 or len(y) < 2:
        return None
    pooled = math.sqrt(((len(x) - 1) * x.var(ddof=1) + (len(y) - 1) * y.var(ddof=1))
                       / (len(x) + len(y) - 2))
    effect = abs(x.mean() - y.mean())
    if effect == 0 or pooled == 0:
        return None if effect == 0 else 2
    d = effect / pooled
    for n in range(2, limit + 1):
        dof = 2 * n - 2
        critical = stats.t.ppf(1 - alpha / 2, dof)
        shift = d * math.sqrt(n / 2)
        achieved = stats.nct.sf(critical, dof, shift) + stats.nct.cdf(-critical, dof, shift)
        if achieved >= power:
            return n
    return limit + 1


def success_area(points: list[tuple[float, float]], budget: float) -> float | None:
    """The area under a run's success curve over [0, budget] steps, over the budget: its mean
    success over the budget, in [0, 1] (trapezoids between evaluations; after the run's last
    evaluation, its last value: a run the stop rule ended had held the goal at consecutive
    evaluations). `points`: (step, success rate) of its evaluations."""
    pts = sorted((float(s), float(v)) for s, v in points if float(s) <= budget)
    if not pts or budget <= 0:
        return None
    if pts[0][0] > 0:
        pts.insert(0, (0.0, 0.0))  # before its first evaluation: nothing learned yet
    if pts[-1][0] < budget:
        pts.append((float(budget), pts[-1][1]))
    steps, values = np.array(pts).T
    return float(np.sum(np.diff(steps) * (values[1:] + values[:-1]) / 2) / budget)


def paired_bootstrap(a: np.ndarray, b: np.ndarray, draws: int = 10_000, seed: int = 0,
                     level: float = 0.95) -> tuple[float, float, float]:
    """mean(a − b) over seeds and episodes, with a two-level bootstrap interval: resample the
    seeds (with replacement), then each drawn seed's episodes. a and b are [seeds, episodes],
    paired on both (the same policy seed and episode seed under two responses)."""
    diff = np.asarray(a, float) - np.asarray(b, float)
    if diff.ndim != 2 or diff.size == 0:
        raise ValueError(f"paired_bootstrap needs [seeds, episodes] arrays, got {diff.shape}")
    rng = np.random.default_rng(seed)
    n_seeds, n_episodes = diff.shape
    means = np.empty(draws)
    for start in range(0, draws, 1000):  # bounded memory
        n = min(1000, draws - start)
        seeds = rng.integers(n_seeds, size=(n, n_seeds))
        episodes = rng.integers(n_episodes, size=(n, n_seeds, n_episodes))
        means[start:start + n] = diff[seeds[..., None], episodes].mean(axis=(1, 2))
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(means, [tail, 100 - tail])
    return float(diff.mean()), float(low), float(high)
