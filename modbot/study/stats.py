"""Studies: the two-sample test the report uses to compare experiments over seeds.

An exact permutation test on mean ranks (the Mann–Whitney U test, exact, with mid-ranks for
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


def midranks(values: np.ndarray) -> np.ndarray:
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    sorted_values = values[order]
    i = 0
    while i < len(values):
        j = i
        while j + 1 < len(values) and sorted_values[j + 1] == sorted_values[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def rank_test(a: list[float], b: list[float], max_exact: int = 200_000, draws: int = 100_000
              ) -> dict[str, Any]:
    """Two-sided exact (or, above `max_exact` splits, Monte-Carlo with a fixed seed)
    permutation test of mean ranks of `a` against `b`."""
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    n, m = len(a_), len(b_)
    if n == 0 or m == 0:
        return {"p": None, "min_p": None, "n": (n, m), "method": "no data"}
    ranks = midranks(np.concatenate([a_, b_]))
    total = ranks.sum()

    def stat(idx) -> float:
        s = ranks[list(idx)].sum()
        return abs(s / n - (total - s) / m)

    observed = stat(range(n)) - 1e-9
    splits = math.comb(n + m, n)
    if splits <= max_exact:
        values = np.array([stat(c) for c in itertools.combinations(range(n + m), n)])
        p = float((values >= observed).mean())
        # The smallest p any outcome with these ranks could give: that of the most extreme
        # split. 2 / splits without ties; ties can make the two extremes differ (then one of
        # them alone is as extreme, 1 / splits) or merge several splits into the extreme one.
        min_p = float((values >= values.max() - 1e-9).mean())
        method = f"exact over {splits} splits"
    else:
        rng = np.random.default_rng(0)
        values = np.array([stat(rng.permutation(n + m)[:n]) for _ in range(draws)])
        p = float(((values >= observed).sum() + 1) / (draws + 1))
        min_p = 2.0 / splits  # without ties; far below any α at these sizes
        method = f"Monte-Carlo, {draws} permutations"
    return {"p": p, "min_p": min(1.0, min_p), "n": (n, m), "method": method}


def verdict(test: dict[str, Any], alpha: float = 0.05) -> str:
    n, m = test["n"]
    if test["p"] is None:
        return "no data"
    if test["p"] <= alpha:
        return f"difference detected (p = {test['p']:.3f} ≤ {alpha})"
    if test["min_p"] > alpha:
        return (f"no difference detectable at n = {n} vs {m}: even the most extreme outcome "
                f"gives p = {test['min_p']:.3f} > {alpha} (p = {test['p']:.3f})")
    return f"no difference detected at n = {n} vs {m} (p = {test['p']:.3f})"


def sign_test(wins: int, losses: int) -> dict[str, Any]:
    """Paired yes/no outcomes (e.g. "held ≥ 80 %" of two policies in the same run): the exact
    two-sided sign test (McNemar's exact test) over the discordant pairs, `wins` one way and
    `losses` the other; ties carry no information and are left out. With n discordant pairs the
    smallest p it can give is 2 / 2^n."""
    n = wins + losses
    if n == 0:
        return {"p": 1.0, "min_p": 1.0, "discordant": (wins, losses)}
    tail = sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2 ** n
    return {"p": min(1.0, 2 * tail), "min_p": min(1.0, 2 / 2 ** n), "discordant": (wins, losses)}
